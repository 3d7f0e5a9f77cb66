// A uPlot chart of several series against time, with PNG and CSV downloads. The caller owns the
// data (plain arrays or typed arrays; null, never NaN, for "no value": uPlot's auto-ranging
// starts from the first non-null value, and a NaN there spoils the axis). Redraws are coalesced
// to one per animation frame, so live updates and slider drags stay cheap.

import uPlot from "uplot";
import { exportButtons } from "./plot-export.js";

function padded(min, max, clamp) {
  let lo = min;
  let hi = max;
  if (!(lo <= hi)) return clamp ? [...clamp] : [0, 1];
  if (clamp) {
    lo = Math.max(lo, clamp[0]);
    hi = Math.min(hi, clamp[1]);
  }
  const span = hi - lo;
  const pad = span > 0 ? span * 0.06 : Math.max(Math.abs(hi) * 0.1, 1);
  return [lo - pad, hi + pad];
}

const legendValue = (u, v) => (v == null || Number.isNaN(v) ? "–" : Number(v.toPrecision(5)).toString());

export class Chart {
  /**
   * @param {HTMLElement} target container: receives the plot and its download buttons
   * @param {{title: string, name: string, series: object[], height?: number, xLabel?: string,
   *          yLabel?: string, y2Label?: string, xRange?: number[], yClamp?: () => number[]|null}} options
   *   series: [{key, label, stroke, dash?, width?, scale?: "y"|"y2", step?, gaps?}]
   */
  constructor(target, options) {
    this.opts = { height: 300, xLabel: "time t [s]", yLabel: "angle [°]", ...options };
    this.plotEl = document.createElement("div");
    this.plotEl.className = "plot chart";
    this.plotEl.setAttribute("role", "img");
    this.plotEl.setAttribute("aria-label", this.opts.title);
    const tools = exportButtons(() => this.opts.name, this.opts.title, () => this.exportData());
    target.replaceChildren(this.plotEl, tools);
    this.x = [];
    this.cols = {};
    this.xView = null;
    this.raf = 0;
    this.onDraw = null;
    this.build(this.opts.series);
    this.resizer = new ResizeObserver(() => this.fit());
    this.resizer.observe(this.plotEl);
  }

  uplotOptions() {
    const { xLabel, yLabel, y2Label, xRange, yClamp } = this.opts;
    const clamp = () => (yClamp ? yClamp() : null);
    const scales = {
      x: { time: false, range: (u, min, max) => (xRange ? [...xRange] : min < max ? [min, max] : [0, 1]) },
      y: { range: (u, min, max) => padded(min, max, clamp()) },
    };
    const axes = [{ label: xLabel }, { scale: "y", label: yLabel }];
    if (y2Label) {
      scales.y2 = { range: (u, min, max) => padded(Math.min(min, 0), Math.max(max, 0), null) };
      axes.push({ scale: "y2", label: y2Label, side: 1, grid: { show: false } });
    }
    const series = [
      { label: "t [s]", value: (u, v) => (v == null ? "–" : v.toFixed(3)) },
      ...this.series.map((s) => ({
        label: s.label,
        stroke: s.stroke,
        width: s.width ?? 1.75,
        dash: s.dash,
        scale: s.scale || "y",
        spanGaps: Boolean(s.gaps),
        points: { show: false },
        paths: s.step ? uPlot.paths.stepped({ align: 1 }) : undefined,
        value: legendValue,
      })),
    ];
    return {
      width: this.width(),
      height: this.opts.height,
      scales,
      series,
      axes,
      legend: { live: true },
      cursor: { drag: { x: true, y: false } },
    };
  }

  width() {
    return Math.max(this.plotEl.clientWidth || 0, 280);
  }

  fit() {
    const width = this.width();
    if (this.uplot && Math.abs(width - this.uplot.width) > 1) {
      this.uplot.setSize({ width, height: this.opts.height });
    }
  }

  /** (Re)create the plot for `series` (uPlot's series are fixed at creation). */
  build(series) {
    if (this.uplot) this.uplot.destroy();
    this.series = series;
    this.uplot = new uPlot(this.uplotOptions(), this.data(), this.plotEl);
  }

  data() {
    const n = this.x.length;
    const empty = () => new Array(n).fill(null);
    return [this.x, ...this.series.map((s) => this.cols[s.key] || empty())];
  }

  /** New x values and columns by series key. */
  setData(x, cols) {
    this.x = x;
    this.cols = { ...cols };
    this.redraw();
  }

  /** Replace (or add) one column. */
  setColumn(key, values) {
    this.cols[key] = values;
    this.redraw();
  }

  /** Redraw at the next animation frame (the arrays may have changed in place). */
  redraw() {
    if (this.raf) return;
    this.raf = requestAnimationFrame(() => {
      this.raf = 0;
      this.uplot.setData(this.data());
      if (this.xView) this.uplot.setScale("x", { min: this.xView[0], max: this.xView[1] });
      if (this.onDraw) this.onDraw(this);
    });
  }

  /** Show only x in [min, max]; null shows everything. */
  zoomX(range) {
    this.xView = range;
    if (range) this.uplot.setScale("x", { min: range[0], max: range[1] });
    else this.redraw();
  }

  exportData() {
    const keys = this.series.map((s) => s.key);
    return {
      uplot: this.uplot,
      title: this.opts.title,
      names: ["t_s", ...keys],
      columns: [this.x, ...keys.map((k) => this.cols[k] || [])],
    };
  }
}

/** Linear interpolation of (tSrc, ySrc) at the instants `tDst` (null outside). */
export function resample(tSrc, ySrc, tDst) {
  const out = new Array(tDst.length).fill(null);
  if (!tSrc || tSrc.length === 0 || !ySrc) return out;
  let j = 0;
  for (let i = 0; i < tDst.length; i++) {
    const t = tDst[i];
    while (j < tSrc.length - 2 && tSrc[j + 1] < t) j++;
    const t0 = tSrc[j];
    const t1 = tSrc[Math.min(j + 1, tSrc.length - 1)];
    if (t < t0 - 1e-9 || t > t1 + 1e-9) continue;
    const y0 = ySrc[j];
    const y1 = ySrc[Math.min(j + 1, ySrc.length - 1)];
    out[i] = t1 > t0 ? y0 + ((y1 - y0) * (t - t0)) / (t1 - t0) : y0;
  }
  return out;
}

/** The held (zero-order) value of the sampled (tSrc, ySrc) at `tDst`: y at the last tSrc ≤ t. */
export function resampleHeld(tSrc, ySrc, tDst) {
  const out = new Array(tDst.length).fill(null);
  if (!tSrc || tSrc.length === 0 || !ySrc) return out;
  let j = 0;
  for (let i = 0; i < tDst.length; i++) {
    while (j < tSrc.length - 1 && tSrc[j + 1] <= tDst[i] + 1e-9) j++;
    if (tDst[i] + 1e-9 >= tSrc[0]) out[i] = ySrc[j];
  }
  return out;
}

/** A colour per index, for several designs on one plot. */
export const PALETTE = [
  "#1f5fbf", "#c2410c", "#15803d", "#7e22ce", "#b91c1c", "#0e7490",
  "#a16207", "#be185d", "#4d7c0f", "#334155", "#9333ea",
];
