// The station's camera beside a run's live plot: /ws/runs/{id}/video (app/realtime/camera_ws.py).
// Binary frames (hardware/station/camera_frames.py): a 38-byte header, then a JPEG. Each picture
// carries the run time it was captured at (the samples' t_s), so the picture shown is the one
// taken at the plot's cursor time, or the newest while the cursor is off the plot. The panel stays
// hidden until the station's camera sends something (most stations have none).

import { wsUrl } from "./api.js";

const HEADER = 38;
const MAGIC = "NXV1";
const FLAG_LOST = 0x01;
const KEEP = 600; // pictures kept for the cursor (a minute at 10 frames/s)
const CLOSE_POLICY = 1008;

/** The header fields and the picture of one video frame (null when it is not one). */
export function decodeVideoFrame(buffer) {
  if (buffer.byteLength < HEADER) return null;
  const view = new DataView(buffer);
  const magic = String.fromCharCode(...new Uint8Array(buffer, 0, 4));
  if (magic !== MAGIC) return null;
  const flags = view.getUint8(4);
  return {
    lost: Boolean(flags & FLAG_LOST),
    width: view.getUint16(6, true),
    height: view.getUint16(8, true),
    stationId: view.getUint32(10, true),
    runId: view.getUint32(14, true),
    seq: view.getUint32(18, true),
    capturedS: view.getFloat64(22, true),
    runTS: view.getFloat64(30, true),
    picture: buffer.slice(HEADER),
  };
}

export class CameraView {
  /** @param {HTMLElement} root the panel: an <img> and a caption are built inside it */
  constructor(root) {
    this.root = root;
    this.img = document.createElement("img");
    this.img.className = "camera-picture";
    this.img.alt = "The station's camera";
    this.caption = document.createElement("p");
    this.caption.className = "camera-caption";
    this.note = document.createElement("p");
    this.note.className = "camera-note";
    this.note.setAttribute("role", "status");
    this.note.hidden = true;
    root.replaceChildren(this.img, this.caption, this.note);
    root.hidden = true;
    this.frames = []; // [{t, seq, url}] in arrival order (t ascending within a run)
    this.cursorT = null;
    this.ws = null;
    this.runId = null;
    this.shown = null;
  }

  /** Show the video of `run` (a RunRead or hello) once it runs on a station; idempotent. */
  follow(run) {
    if (!run || run.status !== "running" || run.station_id == null || run.twin_of_station_id != null) return;
    if (this.runId === run.id && this.ws) return;
    if (this.runId !== run.id) this.reset();
    this.runId = run.id;
    const ws = new WebSocket(wsUrl(`/ws/runs/${run.id}/video`));
    ws.binaryType = "arraybuffer";
    this.ws = ws;
    ws.onmessage = (event) => {
      if (typeof event.data === "string") this.text(event.data);
      else this.binary(event.data);
    };
    ws.onclose = (event) => {
      if (this.ws === ws) this.ws = null;
      if (event.code === CLOSE_POLICY) this.state("refused", `Camera refused: ${event.reason}`);
    };
  }

  /** Stop receiving (the run is over); the pictures stay for the cursor. */
  stop() {
    const ws = this.ws;
    this.ws = null;
    if (ws && ws.readyState <= WebSocket.OPEN) ws.close();
    if (this.shown) this.caption.textContent = this.describe(this.shown, "recorded");
  }

  /** Forget everything (another run is watched). */
  reset() {
    this.stop();
    for (const frame of this.frames) URL.revokeObjectURL(frame.url);
    this.frames = [];
    this.shown = null;
    this.runId = null;
    this.root.hidden = true;
    this.root.dataset.state = "off";
    this.img.removeAttribute("src");
    this.caption.textContent = "";
    this.note.hidden = true;
  }

  text(data) {
    let message;
    try {
      message = JSON.parse(data);
    } catch {
      return;
    }
    if (message.type === "camera" && message.state === "none" && this.frames.length === 0) {
      this.root.dataset.state = "none";
    } else if (message.type === "camera" && message.state === "ended") {
      this.stop(); // the run is over: its pictures stay for the cursor
    }
  }

  binary(buffer) {
    const frame = decodeVideoFrame(buffer);
    if (!frame || (frame.runId !== this.runId && !frame.lost)) return;
    if (frame.lost) {
      const reason = new TextDecoder().decode(frame.picture);
      this.state("lost", `Camera lost: ${reason}. The run goes on; its samples are unaffected.`);
      return;
    }
    const url = URL.createObjectURL(new Blob([frame.picture], { type: "image/jpeg" }));
    this.frames.push({ t: frame.runTS, seq: frame.seq, url });
    if (this.frames.length > KEEP) URL.revokeObjectURL(this.frames.shift().url);
    this.root.dataset.state = "live";
    this.root.hidden = false;
    this.note.hidden = true;
    if (this.cursorT === null) this.display(this.frames[this.frames.length - 1], "live");
  }

  state(name, message) {
    this.root.dataset.state = name;
    this.root.hidden = false;
    this.note.textContent = message;
    this.note.hidden = false;
  }

  /** The plot's cursor is at run time `t` [s] (null: off the plot, show the newest). */
  showAt(t) {
    this.cursorT = t == null || Number.isNaN(t) ? null : t;
    if (this.frames.length === 0) return;
    if (this.cursorT === null) {
      this.display(this.frames[this.frames.length - 1], this.ws ? "live" : "recorded");
      return;
    }
    // The last picture taken at or before the cursor (the first one before it).
    let lo = 0;
    let hi = this.frames.length - 1;
    while (lo < hi) {
      const mid = Math.ceil((lo + hi) / 2);
      if (this.frames[mid].t <= this.cursorT) lo = mid;
      else hi = mid - 1;
    }
    this.display(this.frames[lo], "at the cursor");
  }

  display(frame, how) {
    if (this.shown !== frame) {
      this.img.src = frame.url;
      this.shown = frame;
    }
    this.root.dataset.frameT = String(frame.t);
    this.root.dataset.frameSeq = String(frame.seq);
    this.caption.textContent = this.describe(frame, how);
  }

  describe(frame, how) {
    return frame ? `Camera, ${how}: picture at t = ${frame.t.toFixed(2)} s` : "Camera";
  }
}
