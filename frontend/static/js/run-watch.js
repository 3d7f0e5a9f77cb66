// Submit a run and follow it to its end: queue position and start estimate while queued, live samples over
// /ws/runs/{id} while running, then the complete stored log. Used by the Lab 2 and 3 pages.

import { api } from "./api.js";
import { RunStream } from "./run-stream.js";

export const FINISHED = new Set(["completed", "failed", "cancelled", "interrupted"]);
export const STATUS_LABEL = {
  queued: "Queued",
  assigned: "Assigned",
  running: "Running",
  completed: "Completed",
  failed: "Failed",
  interrupted: "Interrupted",
  cancelled: "Cancelled",
};

function clockTime(iso) {
  const d = iso ? new Date(iso) : null;
  if (!d || Number.isNaN(d.getTime())) return "";
  return [d.getHours(), d.getMinutes(), d.getSeconds()].map((n) => String(n).padStart(2, "0")).join(":");
}

/** Where a queued run stands: "position 2, starts ≈ 10:02:15" (kept live by "queue" messages). */
export function queueDetail(run) {
  const parts = [];
  if (run.queue_position != null) parts.push(`position ${run.queue_position}`);
  if (run.twin_of_station_id != null) return parts.join(""); // waits for a simulator slot
  const eta = clockTime(run.eta ?? run.estimated_start_at);
  parts.push(eta ? `starts ≈ ${eta}` : "no station in service can take it yet");
  return parts.join(", ");
}

/** The queue's {"type": "queue"} message as RunRead fields. */
export function queueFields(message) {
  return { queue_position: message.position, eta: message.eta, estimated_start_at: message.eta };
}

/** A short explanation of a run's status ("position 2, starts ≈ 10:02:15"); a run on a
 * simulated twin always says so. */
export function statusDetail(run) {
  const detail = plainDetail(run);
  if (run.twin_of_station_id == null) return detail;
  const twin = run.twin ? run.twin.label : "simulated twin";
  return detail ? `${twin} — ${detail}` : twin;
}

function plainDetail(run) {
  if (run.status === "queued") return queueDetail(run);
  if (run.status === "assigned") return "starting";
  if (run.status === "running") return "live";
  if (run.status !== "completed" && run.status_reason && run.status_reason !== run.status) {
    return run.status_reason;
  }
  return "";
}

export class RunWatch {
  /**
   * @param {{onStatus?: Function, onHello?: Function, onSamples?: Function, onData?: Function,
   *          onNote?: Function}} handlers
   *   onStatus(run) on every change; onSamples(firstIndex, {name: column}) per live frame;
   *   onData(full, run) with the stored log (GET …/data?format=json) once the run has ended.
   */
  constructor(handlers) {
    this.handlers = handlers;
    this.current = null;
  }

  call(name, ...args) {
    const handler = this.handlers[name];
    if (handler) handler(...args);
  }

  get active() {
    return this.current !== null && !this.current.ended;
  }

  /** POST the run and watch it; ApiError on refusal (422 names the fields). */
  async submit(body) {
    const run = await api("/api/v1/runs", { method: "POST", json: body });
    this.watch(run);
    return run;
  }

  watch(run) {
    this.stop();
    const w = { run, ended: false, stream: null, poll: 0, columns: [] };
    this.current = w;
    this.call("onStatus", run);
    if (FINISHED.has(run.status)) {
      this.finish(w, run.status);
      return;
    }
    w.stream = new RunStream(run.id, {
      onHello: (hello) => {
        w.columns = hello.columns || [];
        if (!FINISHED.has(hello.status)) this.update(w, { status: hello.status, station_id: hello.station_id });
      },
      onFrame: (frame) => {
        const byName = {};
        w.columns.forEach((name, i) => {
          if (i < frame.columns.length) byName[name] = frame.columns[i];
        });
        this.call("onSamples", frame.firstIndex, byName);
      },
      onGap: () => this.call("onNote", "Some live samples were missed; the complete log follows."),
      onLive: (message) =>
        this.call(
          "onNote",
          message.state === "interrupted"
            ? "Live data interrupted (the server lost its link to the other lab servers); the run goes on and its log is stored."
            : "Live data is back; the complete log follows at the end.",
        ),
      onStatus: (message) => {
        this.update(w, { status: message.status });
        if (message.status !== "queued") this.refresh(w);
      },
      onQueue: (message) => this.update(w, queueFields(message)),
      onEnd: (message) => this.finish(w, message.status, message.reason),
      onDenied: (reason) => this.call("onNote", `Live view refused: ${reason}`),
    });
    // The socket pushes the queue position and status; poll only while it is down.
    w.poll = setInterval(() => {
      if (!w.ended && !w.stream.open) this.refresh(w);
    }, 1000);
  }

  update(w, changes) {
    if (w !== this.current || w.ended) return;
    w.run = { ...w.run, ...changes };
    this.call("onStatus", w.run);
    if (FINISHED.has(w.run.status) && !(w.stream && w.stream.open)) this.finish(w, w.run.status);
  }

  async refresh(w) {
    try {
      this.update(w, await api(`/api/v1/runs/${w.run.id}`));
    } catch {
      /* the next poll tries again */
    }
  }

  async finish(w, status, reason) {
    if (w.ended) return;
    w.ended = true;
    clearInterval(w.poll);
    w.run = { ...w.run, status, status_reason: reason ?? w.run.status_reason };
    this.call("onStatus", w.run);
    try {
      const full = await api(`/api/v1/runs/${w.run.id}/data?format=json`);
      if (w === this.current) this.call("onData", full, w.run);
    } catch (err) {
      if (w === this.current) this.call("onNote", `No data: ${err.message}`);
    }
  }

  async cancel() {
    const w = this.current;
    if (!w || w.ended) return;
    try {
      this.update(w, await api(`/api/v1/runs/${w.run.id}/cancel`, { method: "POST" }));
    } catch (err) {
      this.call("onNote", `Cannot cancel: ${err.message}`);
    }
  }

  stop() {
    const w = this.current;
    if (!w) return;
    if (w.stream) w.stream.close();
    clearInterval(w.poll);
    this.current = null;
  }
}
