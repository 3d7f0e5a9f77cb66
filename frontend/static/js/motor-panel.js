// "Run on the motor": submits a design as a run, plots the measurement live over the
// prediction (Figs. 7 and 11), turns the wheel with the measured angle, and keeps the last few
// measured curves for comparison. Markup: the motor_panel macro of templates/_lab_macros.html.

import { CameraView } from "./camera-view.js";
import { Chart, PALETTE, resample } from "./chart.js";
import { plainMessage } from "./form-errors.js";
import { lastFinite, Wheel } from "./wheel.js";
import { RunWatch, STATUS_LABEL, statusDetail } from "./run-watch.js";

const KEEP = 3; // earlier measured curves kept on the plot
const HISTORY_COLOURS = ["#94a3b8", "#c4b5fd", "#fdba74"];

function baseSeries(predictionLabel) {
  return [
    { key: "r", label: "reference r [°]", stroke: "#374151", dash: [4, 4], width: 1.5 },
    { key: "y_pred", label: predictionLabel, stroke: PALETTE[0], dash: [7, 4], width: 2 },
    { key: "y_meas", label: "measured y [°]", stroke: "#c2410c", width: 2 },
    { key: "u_meas", label: "measured u", stroke: "#a3a3a3", width: 1, scale: "y2" },
  ];
}

export class MotorPanel {
  /**
   * @param {HTMLElement} root the panel (data-role children: run, cancel, status, meta, note,
   *   error, plot, wheel)
   * @param {{name: string, title: string, body: () => object | Promise<object>,
   *          label?: () => string, stationName?: (id: number) => string}} options
   *   body(): the POST /api/v1/runs body, or a promise of it (throw an Error with a message to
   *   refuse); label(): how this run is named on the plot once superseded ("kp 0.5, ki 5");
   *   stationName(id): the station's name for "on S03".
   */
  constructor(root, { name, title, body, label = () => "", stationName = (id) => `station #${id}` }) {
    this.root = root;
    this.name = name;
    this.body = body;
    this.label = label;
    this.stationName = stationName;
    this.el = (role) => root.querySelector(`[data-role="${role}"]`);
    this.predictionLabel = "predicted y [°]";
    this.history = []; // [{key, label, t, y}]
    this.prediction = null;
    this.x = [];
    this.cols = {};
    this.chart = new Chart(this.el("plot"), {
      title,
      name,
      series: baseSeries(this.predictionLabel),
      y2Label: "power u",
      height: 320,
    });
    this.wheel = new Wheel(this.el("wheel"));
    this.camera = new CameraView(this.el("camera"));
    this.hookCursor();
    this.watch = new RunWatch({
      onStatus: (run) => this.showStatus(run),
      onSamples: (first, byName) => this.place(first, byName),
      onData: (full, run) => this.complete(full, run),
      onNote: (text) => (this.el("note").textContent = text),
    });
    this.el("run").addEventListener("click", () => this.run());
    this.el("cancel").addEventListener("click", () => this.watch.cancel());
  }

  /**
   * Show `prediction` ({t_s, r, y_deg}) labelled `label`. Unless a run is in progress, the plot
   * moves to the prediction's grid and a finished run's measurement joins the earlier curves.
   */
  setPrediction(prediction, label = "predicted y [°]") {
    this.prediction = prediction;
    if (label !== this.predictionLabel) {
      this.predictionLabel = label;
      this.rebuild();
    }
    if (!this.watch.active) {
      this.keepPrevious();
      this.x = prediction ? prediction.t_s : [];
      this.cols = prediction ? { r: prediction.r } : {};
    }
    this.refill();
  }

  series() {
    const extra = this.history.map((h, i) => ({
      key: h.key,
      label: h.label,
      stroke: HISTORY_COLOURS[i % HISTORY_COLOURS.length],
      width: 1.5,
    }));
    return [...baseSeries(this.predictionLabel), ...extra];
  }

  rebuild() {
    this.chart.build(this.series());
    this.hookCursor();
  }

  /** The camera shows the picture taken at the plot's cursor time (the newest off the plot). */
  hookCursor() {
    const hooks = this.chart.uplot.hooks;
    hooks.setCursor = [
      ...(hooks.setCursor || []),
      (u) => this.camera.showAt(u.cursor.idx == null ? null : u.data[0][u.cursor.idx]),
    ];
  }

  /** Prediction and earlier runs on the current grid, then redraw. */
  refill() {
    const p = this.prediction;
    this.cols.y_pred = p ? resample(p.t_s, p.y_deg, this.x) : undefined;
    for (const h of this.history) this.cols[h.key] = resample(h.t, h.y, this.x);
    this.chart.setData(this.x, this.cols);
  }

  async run() {
    const error = this.el("error");
    const button = this.el("run");
    if (button.disabled) return; // a click while the body is still being prepared
    error.hidden = true;
    button.disabled = true;
    try {
      const body = await this.body();
      this.root.dataset.complete = "false";
      this.keepPrevious();
      const run = await this.watch.submit(body);
      this.startGrid(run);
    } catch (err) {
      error.textContent = plainMessage(err);
      error.hidden = false;
      button.disabled = this.watch.active;
    }
  }

  /** "on S03", "on the simulated twin of S03", "for S03" (queued for it), or "". */
  where(run) {
    if (run.twin_of_station_id != null) return `on the simulated twin of ${this.stationName(run.twin_of_station_id)}`;
    if (run.station_id != null) return `on ${this.stationName(run.station_id)}`;
    if (run.requested_station_id != null) return `for ${this.stationName(run.requested_station_id)}`;
    return "";
  }

  keepPrevious() {
    const y = this.cols.y_meas;
    if (!this.lastRun || !y || !Number.isFinite(lastFinite(y))) return;
    const label = `run #${this.lastRun.id} y [°]${this.lastRun.label ? ` (${this.lastRun.label})` : ""}`;
    this.history.unshift({ key: `y_run${this.lastRun.id}`, label, t: this.x, y });
    this.history = this.history.slice(0, KEEP);
    this.lastRun = null;
    this.rebuild();
  }

  startGrid(run) {
    const n = Math.round((run.duration_s * 1000) / run.ts_ms);
    const ts = run.ts_ms / 1000;
    this.x = Float64Array.from({ length: n }, (_, i) => i * ts);
    this.cols = {
      r: this.prediction ? resample(this.prediction.t_s, this.prediction.r, this.x) : undefined,
      y_meas: new Array(n).fill(null), // null, not NaN: see chart.js
      u_meas: new Array(n).fill(null),
    };
    this.lastRun = { id: run.id, label: this.label() };
    this.camera.reset();
    this.chart.opts.name = `${this.name}-run${run.id}`;
    this.samples = 0;
    this.el("note").textContent = "";
    this.refill();
  }

  place(first, byName) {
    const y = byName.y_deg;
    if (!y || !this.cols.y_meas) return;
    const end = Math.min(first + y.length, this.x.length);
    const u = byName.u;
    for (let i = first; i < end; i++) {
      this.cols.y_meas[i] = y[i - first];
      if (u) this.cols.u_meas[i] = u[i - first];
    }
    this.samples = Math.max(this.samples, end);
    this.wheel.set(lastFinite(y));
    this.el("samples").textContent = String(this.samples);
    this.chart.redraw();
  }

  complete(full, run) {
    this.camera.stop();
    const d = full.data;
    this.x = d.t_s;
    this.cols = { r: d.r, y_meas: d.y_deg, u_meas: d.u };
    this.refill();
    this.wheel.set(lastFinite(d.y_deg));
    this.wheel.announce();
    this.el("samples").textContent = String(d.y_deg.length);
    this.root.dataset.runId = String(run.id);
    this.root.dataset.complete = "true";
    if (full.complete === false) this.el("note").textContent = "The stored log is incomplete.";
  }

  showStatus(run) {
    const status = this.el("status");
    const detail = statusDetail(run);
    const label = STATUS_LABEL[run.status] || run.status;
    status.dataset.status = run.status;
    status.className = `status status-${run.status}`;
    status.textContent = detail ? `${label} — ${detail}` : label;
    this.el("run-id").textContent = `#${run.id}`;
    this.el("station").textContent = this.where(run);
    this.camera.follow(run);
    const active = this.watch.active;
    this.el("run").disabled = active;
    this.el("cancel").hidden = !active;
    if (active) this.root.dataset.complete = "false";
  }
}
