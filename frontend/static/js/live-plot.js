// Live plot of one run with uPlot (see shared/docs/frontend.md):
// one fixed-capacity Float64Array per column, websocket handlers only write samples and mark the
// plot dirty, and one requestAnimationFrame loop calls setData at most once per frame with
// subarray views (no allocation per frame).

import uPlot from "uplot";

const PLOTTED = ["t_s", "y_deg", "u", "r"]; // x first, then the series in uPlot's order
const DEFAULT_COLUMNS = ["t_s", "r", "y_deg", "u"];

function padRange(min, max, fallback) {
  if (!(min <= max)) return fallback; // nothing yet (or NaN)
  const span = max - min;
  const pad = span > 0 ? span * 0.05 : Math.max(Math.abs(max) * 0.1, 1);
  return [min - pad, max + pad];
}

export class LivePlot {
  /**
   * @param {HTMLElement} target element that receives the chart (its width is followed)
   * @param {{height?: number, onDraw?: (plot: LivePlot) => void}} [options]
   */
  constructor(target, { height = 360, onDraw } = {}) {
    this.target = target;
    this.height = height;
    this.onDraw = onDraw;
    this.tsS = 0.01;
    this.durationS = 10;
    this.columns = DEFAULT_COLUMNS;
    this.dirty = false;
    this.raf = 0;
    this.allocate(0);
    this.uplot = new uPlot(this.options(), this.views(), target);
    this.resizer = new ResizeObserver(() => this.fit());
    this.resizer.observe(target);
    this.loop = this.loop.bind(this);
    this.raf = requestAnimationFrame(this.loop);
  }

  options() {
    const degRange = () => padRange(this.min.y_deg, this.max.y_deg, [0, 100]);
    const powerRange = () => {
      const lo = Math.min(this.min.u, this.min.r);
      const hi = Math.max(this.max.u, this.max.r);
      const [a, b] = padRange(lo, hi, [-5, 25]);
      return [Math.min(a, 0), Math.max(b, 0)];
    };
    return {
      width: this.width(),
      height: this.height,
      scales: {
        x: { time: false, range: () => [0, this.durationS] },
        deg: { range: degRange },
        power: { range: powerRange },
      },
      series: [
        { label: "t [s]", value: (u, v) => (v == null ? "–" : v.toFixed(3)) },
        { label: "angle y [°]", scale: "deg", stroke: "#1f5fbf", width: 2, points: { show: false },
          value: (u, v) => (v == null || Number.isNaN(v) ? "–" : v.toFixed(1)) },
        { label: "input u", scale: "power", stroke: "#d9480f", width: 1.5, points: { show: false },
          value: (u, v) => (v == null || Number.isNaN(v) ? "–" : v.toFixed(0)) },
        { label: "reference r", scale: "power", stroke: "#374151", width: 1.5, dash: [4, 4],
          points: { show: false },
          value: (u, v) => (v == null || Number.isNaN(v) ? "–" : v.toFixed(1)) },
      ],
      axes: [
        { label: "time t [s]" },
        { scale: "deg", label: "angle y [°]", stroke: "#1f5fbf" },
        { scale: "power", label: "power u, r", side: 1, stroke: "#d9480f", grid: { show: false } },
      ],
      legend: { live: true },
      cursor: { drag: { x: true, y: false } },
    };
  }

  width() {
    return Math.max(this.target.clientWidth || 0, 280);
  }

  fit() {
    const width = this.width();
    if (this.uplot && Math.abs(width - this.uplot.width) > 1) {
      this.uplot.setSize({ width, height: this.height });
    }
  }

  /** Buffers for `capacity` samples: x on the sample grid (so gaps stay ordered), series NaN. */
  allocate(capacity) {
    this.capacity = capacity;
    this.data = {};
    for (const name of PLOTTED) this.data[name] = new Float64Array(capacity);
    for (let i = 0; i < capacity; i++) this.data.t_s[i] = i * this.tsS;
    for (const name of PLOTTED.slice(1)) this.data[name].fill(NaN);
    this.seen = new Uint8Array(capacity);
    this.length = 0; // highest sample index received + 1
    this.count = 0; // distinct samples received
    this.min = { y_deg: Infinity, u: Infinity, r: Infinity };
    this.max = { y_deg: -Infinity, u: -Infinity, r: -Infinity };
  }

  grow(needed) {
    const old = this.data;
    const oldSeen = this.seen;
    const keep = { length: this.length, count: this.count, min: this.min, max: this.max };
    this.allocate(Math.max(needed, this.capacity * 2));
    for (const name of PLOTTED) this.data[name].set(old[name].subarray(0, keep.length));
    this.seen.set(oldSeen.subarray(0, keep.length));
    Object.assign(this, keep);
  }

  views() {
    const n = this.length;
    return PLOTTED.map((name) => this.data[name].subarray(0, n));
  }

  /** Start over for a run: `{columns, ts_ms, duration_s}` from the websocket's "run" message. */
  reset({ columns, ts_ms: tsMs, duration_s: durationS }) {
    this.columns = Array.isArray(columns) && columns.length ? columns : DEFAULT_COLUMNS;
    this.tsS = (tsMs || 10) / 1000;
    this.durationS = durationS || 10;
    this.allocate(Math.ceil(this.durationS / this.tsS) + 2);
    this.markDirty();
  }

  /**
   * Place N samples at run indices [firstIndex, firstIndex + N). `frameColumns` follow the order
   * of `this.columns` (the "run" message). Duplicates and late joiners need nothing special.
   */
  place(firstIndex, frameColumns) {
    const n = frameColumns.length ? frameColumns[0].length : 0;
    if (n === 0) return;
    const end = firstIndex + n;
    if (end > this.capacity) this.grow(end);
    for (const name of PLOTTED) {
      const c = this.columns.indexOf(name);
      if (c < 0 || c >= frameColumns.length) continue;
      const source = frameColumns[c];
      this.data[name].set(source, firstIndex);
      if (name !== "t_s") this.track(name, source);
    }
    for (let i = firstIndex; i < end; i++) {
      if (!this.seen[i]) {
        this.seen[i] = 1;
        this.count++;
      }
    }
    if (end > this.length) this.length = end;
    this.markDirty();
  }

  track(name, values) {
    let lo = this.min[name];
    let hi = this.max[name];
    for (let i = 0; i < values.length; i++) {
      const v = values[i];
      if (v < lo) lo = v;
      if (v > hi) hi = v;
    }
    this.min[name] = lo;
    this.max[name] = hi;
  }

  /** Replace everything with a complete run: `columns` (names) and `arrays` in that order. */
  replaceAll(columns, arrays) {
    const n = arrays.length ? arrays[0].length : 0;
    this.columns = columns;
    this.allocate(Math.max(n, Math.ceil(this.durationS / this.tsS) + 2));
    this.place(0, arrays);
  }

  markDirty() {
    this.dirty = true;
  }

  loop() {
    this.raf = requestAnimationFrame(this.loop);
    if (!this.dirty) return;
    this.dirty = false;
    this.uplot.setData(this.views());
    if (this.onDraw) this.onDraw(this);
  }

  destroy() {
    cancelAnimationFrame(this.raf);
    this.resizer.disconnect();
    this.uplot.destroy();
  }
}
