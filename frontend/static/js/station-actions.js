// Every instructor action on one station, for the Stations page and the lab wall's tiles:
// identify (beep), health check, calibrate, abort the current run, maintenance with a reason,
// return to service, its history and its camera. Abort asks first, and so does maintenance while a run is
// going on (in its dialog); the outcome or the API's refusal is written beside the station.

import { api } from "./api.js";
import { confirmAction, takeOutOfService } from "./station-dialogs.js";
import { openCamera } from "./station-camera.js";
import { openHistory } from "./station-history.js";

/** A StationRead (Stations page) or a WallStation (wall) as the actions need it. */
export function actionView(s) {
  const runId = s.current_run_id ?? (s.run ? s.run.id : null);
  const runWho = s.run ? (s.run.team ?? "staff") : null;
  return { id: s.id, name: s.name, status: s.status, runId, runWho };
}

function button(label, title, action) {
  const b = document.createElement("button");
  b.type = "button";
  b.textContent = label;
  b.title = title;
  b.dataset.action = action;
  return b;
}

export class StationActions {
  /** `onChanged(station)` gets a StationRead an action returned (the push follows anyway). */
  constructor(station, { onChanged = () => {} } = {}) {
    this.station = actionView(station);
    this.onChanged = onChanged;
    this.root = document.createElement("div");
    this.root.className = "station-actions";
    this.group = document.createElement("div");
    this.group.className = "station-buttons";
    this.group.setAttribute("role", "group");
    this.group.setAttribute("aria-label", `Actions on ${station.name}`);
    const b = {
      identify: button("Identify", "Make the brick beep, to find it in the room", "identify"),
      health: button("Health check", "A short pulse test judged against the baseline", "health-check"),
      calibrate: button("Calibrate", "Run the standard pulse test and store its fit as the baseline", "calibrate"),
      abort: button("Abort run", "Stop the station's current run (its samples so far are kept)", "abort"),
      maintenance: button("Maintenance…", "Take the station out of service, saying why", "maintenance"),
      back: button("Return to service", "End maintenance and clear a fault", "return"),
      history: button("History", "Past calibrations and health checks, with the calibration's fit", "history"),
      camera: button("Camera", "The station's camera, live (idle or not)", "camera"),
    };
    this.buttons = b;
    this.note = document.createElement("p");
    this.note.className = "station-note";
    this.note.setAttribute("aria-live", "polite");
    this.group.append(...Object.values(b));
    this.root.append(this.group, this.note);
    b.identify.addEventListener("click", () => this.run(b.identify, () => this.identify()));
    b.health.addEventListener("click", () => this.run(b.health, () => this.queue("health-check", "Health check")));
    b.calibrate.addEventListener("click", () => this.run(b.calibrate, () => this.queue("calibrate", "Calibration")));
    b.abort.addEventListener("click", () => this.run(b.abort, () => this.abort()));
    b.maintenance.addEventListener("click", () => this.run(b.maintenance, () => this.maintenance()));
    b.back.addEventListener("click", () => this.run(b.back, () => this.back()));
    b.history.addEventListener("click", () => openHistory(this.station));
    b.camera.addEventListener("click", () => openCamera(this.station));
    this.update(station);
  }

  /** The station's new state: which actions apply now. */
  update(station) {
    this.raw = station;
    this.station = actionView(station);
    const { status, runId } = this.station;
    this.buttons.maintenance.hidden = status === "maintenance";
    this.buttons.back.hidden = status !== "maintenance" && status !== "faulted";
    this.buttons.abort.disabled = runId == null;
    this.buttons.abort.title = runId == null ? "No run is going on" : `Stop run #${runId} now (its samples so far are kept)`;
    if (this.stopping != null && runId !== this.stopping) { // the aborted run has ended
      this.say(`Run #${this.stopping}: stopped`);
      this.stopping = null;
    }
  }

  say(text, failed = false) {
    this.note.textContent = text;
    this.note.classList.toggle("error", failed);
  }

  async run(b, action) {
    b.disabled = true;
    this.say("");
    try {
      const said = await action();
      if (said) this.say(said);
    } catch (err) {
      this.say(`${b.textContent.replace("…", "")}: ${err.message}`, true);
    } finally {
      b.disabled = false;
      this.update(this.raw);
    }
  }

  post(action, json) {
    return api(`/api/v1/stations/${this.station.id}/${action}`, { method: "POST", json });
  }

  async identify() {
    this.say(`Asking ${this.station.name} to beep…`);
    const reply = await this.post("identify");
    return reply.ok ? `${this.station.name} beeped` : `${this.station.name} did not beep: ${reply.detail || "no reason given"}`;
  }

  async queue(action, what) {
    const queued = await this.post(action);
    return `${what} queued as run #${queued.run_id}: the verdict follows in the history`;
  }

  async abort() {
    const { name, runId, runWho } = this.station;
    const yes = await confirmAction({
      title: `Abort run #${runId} on ${name}?`,
      text: `${runWho && runWho !== "staff" ? `${runWho}'s` : "The"} run stops now; the samples so far are kept.`,
      confirm: "Abort the run",
    });
    if (!yes) return "";
    const aborted = await this.post("abort");
    if (aborted.status !== "cancelled") this.stopping = aborted.run_id;
    return `Run #${aborted.run_id}: ${aborted.status === "cancelled" ? "cancelled" : "stopping…"}`;
  }

  async maintenance() {
    const done = await takeOutOfService(this.station);
    if (!done) return "";
    this.onChanged(done);
    return `Out of service: ${done.status_reason}`;
  }

  async back() {
    const done = await this.post("return");
    this.onChanged(done);
    return `${this.station.name} is back in service`;
  }
}
