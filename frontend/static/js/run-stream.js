// Client of /ws/runs/{id}: a "run" hello, binary sample frames, "status" messages, "queue"
// messages ({position, eta}) while queued, "live" messages ({state: "interrupted" | "resumed"})
// when the server loses and regains the live data of other server processes, then "end".
// Reconnects (a late joiner receives what the run produced so far) until the end arrives.

import { wsUrl } from "./api.js";
import { decodeFrame, FrameError } from "./frames.js";

const CLOSE_POLICY = 1008;

export class RunStream {
  /**
   * @param {number} runId
   * @param {{onHello?: Function, onFrame?: Function, onStatus?: Function, onQueue?: Function,
   *          onEnd?: Function, onGap?: Function, onDenied?: Function, onConnection?: Function,
   *          onLive?: Function}} handlers
   */
  constructor(runId, handlers) {
    this.runId = runId;
    this.handlers = handlers;
    this.ws = null;
    this.ended = false;
    this.closed = false;
    this.nextSeq = null;
    this.retryMs = 1000;
    this.timer = 0;
    this.connect();
  }

  get open() {
    return this.ws !== null && this.ws.readyState === WebSocket.OPEN;
  }

  connect() {
    const ws = new WebSocket(wsUrl(`/ws/runs/${this.runId}`));
    ws.binaryType = "arraybuffer";
    this.ws = ws;
    this.nextSeq = null;
    ws.onopen = () => {
      this.retryMs = 1000;
      this.call("onConnection", true);
    };
    ws.onmessage = (event) => {
      if (typeof event.data === "string") this.text(event.data);
      else this.binary(event.data);
    };
    ws.onclose = (event) => {
      this.call("onConnection", false);
      if (this.ended || this.closed) return;
      if (event.code === CLOSE_POLICY) {
        this.closed = true;
        this.call("onDenied", event.reason || "you may not watch this run");
        return;
      }
      this.timer = setTimeout(() => this.connect(), this.retryMs);
      this.retryMs = Math.min(this.retryMs * 2, 10000);
    };
  }

  text(data) {
    let message;
    try {
      message = JSON.parse(data);
    } catch {
      return;
    }
    if (message.type === "run") this.call("onHello", message);
    else if (message.type === "status") this.call("onStatus", message);
    else if (message.type === "queue") this.call("onQueue", message);
    else if (message.type === "live") this.call("onLive", message);
    else if (message.type === "end") {
      this.ended = true;
      this.call("onEnd", message);
      this.close();
    }
  }

  binary(buffer) {
    let frame;
    try {
      frame = decodeFrame(buffer);
    } catch (err) {
      if (err instanceof FrameError) return; // a frame we cannot read: the final log will follow
      throw err;
    }
    if (frame.runId !== this.runId) return;
    if (!frame.isLog) {
      if (this.nextSeq !== null && frame.seq > this.nextSeq) this.call("onGap", frame);
      if (this.nextSeq === null || frame.seq >= this.nextSeq) this.nextSeq = frame.seq + 1;
    }
    this.call("onFrame", frame);
  }

  call(name, ...args) {
    const handler = this.handlers[name];
    if (handler) handler(...args);
  }

  close() {
    this.closed = true;
    clearTimeout(this.timer);
    if (this.ws && this.ws.readyState <= WebSocket.OPEN) this.ws.close();
  }
}
