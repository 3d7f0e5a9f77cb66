// One station tile of the lab wall: name, status, battery, team and run, a small uPlot of the
// last 20 s of angle and reference, time left, the station's own queue, and the instructor's
// actions on the station behind an "Actions" disclosure. Samples go into
// fixed-capacity Float64Arrays (slid with copyWithin, passed to uPlot as subarray views); the
// wall's single animation loop calls draw() on dirty tiles at most 10 times a second.

import uPlot from "uplot";
import { StationActions } from "./station-actions.js";

export const WINDOW_S = 20;
const CAPACITY = 2 * WINDOW_S * 20; // two windows of the server's 20 samples/s
const HEIGHT = 96;

function el(tag, className, text) {
  const node = document.createElement(tag);
  if (className) node.className = className;
  if (text !== undefined) node.textContent = text;
  return node;
}

function range(lo, hi, fallback) {
  if (!(lo <= hi)) return fallback;
  const pad = hi > lo ? (hi - lo) * 0.08 : Math.max(Math.abs(hi) * 0.1, 1);
  return [lo - pad, hi + pad];
}

function extent(values, n) {
  let lo = Infinity;
  let hi = -Infinity;
  for (let i = 0; i < n; i++) {
    const v = values[i];
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  return [lo, hi];
}

export class Tile {
  constructor(station) {
    this.id = station.id;
    this.root = el("article", "tile");
    this.root.dataset.stationId = String(station.id);
    this.root.dataset.points = "0";
    const head = el("div", "tile-head");
    this.name = el("h2", "tile-name", station.name);
    this.status = el("span", "status");
    this.battery = el("span", "tile-battery");
    head.append(this.name, this.status, this.battery);
    this.run = el("p", "tile-run");
    this.plotEl = el("div", "tile-plot");
    this.plotEl.setAttribute("role", "img");
    this.plotEl.setAttribute("aria-label", `${station.name}: angle and reference, last ${WINDOW_S} s`);
    const foot = el("div", "tile-foot");
    this.left = el("span", "tile-left", "–");
    this.bar = el("span");
    const track = el("div", "tile-bar");
    track.append(this.bar);
    this.queue = el("span", "tile-queue");
    foot.append(this.left, track, this.queue);
    this.menu = el("details", "tile-menu");
    const summary = el("summary", "", "Actions");
    summary.setAttribute("aria-label", `Actions on ${station.name}`);
    this.actions = new StationActions(station);
    this.menu.append(summary, this.actions.root);
    this.root.append(head, this.run, this.plotEl, foot, this.menu);
    this.t = new Float64Array(CAPACITY);
    this.y = new Float64Array(CAPACITY);
    this.r = new Float64Array(CAPACITY);
    this.n = 0;
    this.runId = null;
    this.shared = true; // r on the angle's scale (a closed loop's reference is an angle)
    this.dirty = true;
    this.current = null;
    this.plot = null;
  }

  /** Create the plot once the tile is in the page (uPlot needs a width). */
  mount() {
    const width = Math.max(this.plotEl.clientWidth, 160);
    const deg = () => {
      const [ylo, yhi] = extent(this.y, this.n);
      if (!this.shared) return range(ylo, yhi, [0, 100]);
      const [rlo, rhi] = extent(this.r, this.n);
      return range(Math.min(ylo, rlo), Math.max(yhi, rhi), [0, 100]);
    };
    const ref = () => (this.shared ? deg() : range(...extent(this.r, this.n), [-5, 25]));
    const opts = {
      width,
      height: HEIGHT,
      legend: { show: false },
      cursor: { show: false },
      scales: {
        x: { time: false, range: () => this.window() },
        deg: { range: deg },
        ref: { range: ref },
      },
      series: [
        {},
        { scale: "deg", stroke: "#1f5fbf", width: 1.5, points: { show: false } },
        { scale: "ref", stroke: "#374151", width: 1, dash: [4, 3], points: { show: false } },
      ],
      axes: [
        { size: 22, font: "10px sans-serif", ticks: { size: 3 } },
        { scale: "deg", size: 36, font: "10px sans-serif", ticks: { size: 3 } },
      ],
    };
    this.plot = new uPlot(opts, this.views(), this.plotEl);
  }

  window() {
    const last = this.n ? this.t[this.n - 1] : 0;
    return last > WINDOW_S ? [last - WINDOW_S, last] : [0, WINDOW_S];
  }

  views() {
    return [this.t.subarray(0, this.n), this.y.subarray(0, this.n), this.r.subarray(0, this.n)];
  }

  /** The station's new state (a WallStation of the snapshot). */
  update(station, clock) {
    this.current = station;
    this.root.dataset.status = station.status;
    this.status.className = `status status-${station.status}`;
    this.status.textContent = station.status;
    this.status.title = station.status_reason || "";
    const mv = station.battery_mv;
    this.battery.textContent = mv == null ? "" : `${(mv / 1000).toFixed(2)} V`;
    const run = station.run;
    this.root.dataset.runId = run ? String(run.id) : "";
    this.run.className = "tile-run";
    if (run && run.id !== this.runId) this.startRun(run);
    if (run) {
      const who = run.team ?? "staff"; // a team's name as it was given ("Team 1", "Red")
      this.run.textContent = `${who} · #${run.id}${run.label ? ` ${run.label}` : ""}`;
      this.run.title = this.run.textContent;
    } else if (station.status_reason) {
      this.run.textContent = station.status_reason;
      this.run.className = "tile-run tile-reason";
    } else {
      this.run.textContent = this.runId ? `last run #${this.runId}` : "";
    }
    this.queue.textContent = station.queued ? `${station.queued} queued` : "";
    this.actions.update(station);
    this.tick(clock);
  }

  startRun(run) {
    this.runId = run.id;
    this.shared = run.controller !== "open_loop";
    this.n = 0;
    this.dirty = true;
  }

  /** Append a run's samples (t, y, r); older or repeated times are ignored. */
  append(runId, t, y, r) {
    if (runId !== this.runId) return;
    const last = this.n ? this.t[this.n - 1] : -Infinity;
    let start = 0;
    while (start < t.length && t[start] <= last) start++;
    const k = t.length - start;
    if (k <= 0) return;
    if (this.n + k > CAPACITY) {
      const keep = Math.max(0, CAPACITY / 2 - k);
      for (const a of [this.t, this.y, this.r]) a.copyWithin(0, this.n - keep, this.n);
      this.n = keep;
    }
    for (let i = start; i < t.length; i++, this.n++) {
      this.t[this.n] = t[i];
      this.y[this.n] = y[i];
      this.r[this.n] = r[i];
    }
    this.dirty = true;
  }

  /** Time left in the run: `clock()` is the server's time now [ms since the epoch]. */
  tick(clock) {
    const run = this.current && this.current.run;
    if (!run) {
      this.left.textContent = "–";
      this.bar.style.width = "0";
      return;
    }
    if (!run.started_at) {
      this.left.textContent = "starting…";
      this.bar.style.width = "0";
      return;
    }
    const elapsed = (clock() - Date.parse(run.started_at)) / 1000;
    const left = Math.max(0, run.duration_s - elapsed);
    this.left.textContent = `${Math.ceil(left)} s left`;
    this.bar.style.width = `${Math.min(100, (100 * elapsed) / run.duration_s).toFixed(1)}%`;
  }

  draw() {
    if (!this.dirty || !this.plot) return;
    this.dirty = false;
    this.plot.setData(this.views());
    this.root.dataset.points = String(this.n);
  }

  fit() {
    if (!this.plot) return;
    const width = Math.max(this.plotEl.clientWidth, 160);
    if (Math.abs(width - this.plot.width) > 1) this.plot.setSize({ width, height: HEIGHT });
  }

  destroy() {
    if (this.plot) this.plot.destroy();
    this.root.remove();
  }
}
