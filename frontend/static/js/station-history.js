// A station's history in a dialog: its calibrations (the fit of each, plotted with uPlot against
// the pulse run it was fitted to) and the verdicts of its health checks and calibrations, newest
// first, ten at a time.

import uPlot from "uplot";
import { api } from "./api.js";

const PAGE = 10;
let view = null;

function el(tag, props = {}, ...children) {
  const node = Object.assign(document.createElement(tag), props);
  node.append(...children);
  return node;
}

const when = (iso) => new Date(iso).toLocaleString([], { dateStyle: "medium", timeStyle: "short" });

function table(caption, heads) {
  const t = el("table", {}, el("caption", { className: "visually-hidden" }, caption));
  const row = el("tr");
  for (const h of heads) row.append(el("th", { scope: "col", textContent: h }));
  t.append(el("thead", {}, row), el("tbody"));
  return t;
}

function build() {
  const title = el("h2", { id: "history-title" });
  const close = el("button", { type: "button", id: "history-close" }, "Close");
  const plot = el("div", { id: "history-plot", className: "history-plot" });
  plot.setAttribute("role", "img");
  const plotNote = el("p", { id: "history-plot-note", className: "hint" });
  const calibrations = table("Calibrations, newest first", ["Fitted", "k [°/(s·unit)]", "ζ", "ωn [rad/s]", "Dead zone", "RMS misfit [°]", ""]);
  calibrations.id = "history-calibrations";
  const checks = table("Health checks and calibrations, newest first", ["When", "What", "Verdict", "Figures"]);
  checks.id = "history-checks";
  const more = el("button", { type: "button", id: "history-more", hidden: true }, "Older checks");
  const error = el("p", { className: "alert error", role: "alert", hidden: true });
  const dialog = el("dialog", { id: "history-dialog", className: "station-dialog history-dialog" },
    el("div", { className: "card-head" }, title, close), error,
    el("h3", {}, "Calibration fit"), plot, plotNote,
    el("h3", {}, "Calibrations"), el("div", { className: "table-wrap" }, calibrations),
    el("h3", {}, "Verdicts"), el("div", { className: "table-wrap" }, checks), more);
  dialog.setAttribute("aria-labelledby", "history-title");
  document.body.append(dialog);
  close.addEventListener("click", () => dialog.close());
  dialog.addEventListener("close", () => {
    if (view.chart) view.chart.destroy();
    view.chart = null;
  });
  more.addEventListener("click", () => loadChecks(view.offset));
  new ResizeObserver(() => {
    const width = plotWidth(plot);
    if (view.chart && Math.abs(view.chart.width - width) > 1) view.chart.setSize({ width, height: 240 });
  }).observe(plot);
  return { dialog, title, plot, plotNote, calibrations, checks, more, error, chart: null, station: null, offset: 0 };
}

/** Open the history of `station` ({id, name}). */
export async function openHistory(station) {
  view ??= build();
  view.station = station;
  view.offset = 0;
  view.title.textContent = `${station.name} · history`;
  view.error.hidden = true;
  view.calibrations.tBodies[0].replaceChildren();
  view.checks.tBodies[0].replaceChildren();
  view.plotNote.textContent = "Loading…";
  view.plot.setAttribute("aria-label", `${station.name}: no calibration to plot`);
  view.dialog.showModal();
  try {
    const [rows] = await Promise.all([
      api(`/api/v1/stations/${station.id}/calibrations?limit=${PAGE}`),
      loadChecks(0),
    ]);
    showCalibrations(rows);
    if (rows.length) await plotFit(rows[0]);
    else view.plotNote.textContent = "Not calibrated yet: Calibrate runs the standard pulse test.";
  } catch (err) {
    view.error.textContent = `Cannot load the history: ${err.message}`;
    view.error.hidden = false;
  }
}

function showCalibrations(rows) {
  const body = view.calibrations.tBodies[0];
  body.replaceChildren(...rows.map((c) => {
    const show = el("button", { type: "button", textContent: "Plot" });
    show.setAttribute("aria-label", `Plot the fit of ${when(c.fitted_at)}`);
    show.addEventListener("click", () => plotFit(c));
    const tr = el("tr");
    tr.dataset.calibrationId = String(c.id);
    for (const text of [when(c.fitted_at), c.k.toFixed(3), c.zeta.toFixed(3), c.wn_rad_s.toFixed(1),
      c.deadzone.toFixed(2), c.residual_rms_deg.toFixed(2)]) tr.append(el("td", { textContent: text }));
    tr.append(el("td", {}, show));
    return tr;
  }));
  if (!rows.length) body.append(el("tr", {}, el("td", { colSpan: 7, textContent: "No calibration yet." })));
}

async function loadChecks(offset) {
  const rows = await api(`/api/v1/stations/${view.station.id}/checks?limit=${PAGE}&offset=${offset}`);
  const body = view.checks.tBodies[0];
  if (offset === 0) body.replaceChildren();
  for (const c of rows) {
    const verdict = el("span", { className: c.ok ? "health-ok" : "health-failed", textContent: c.ok ? "passed" : "failed" });
    const tr = el("tr");
    tr.dataset.ok = String(c.ok);
    tr.append(el("td", { textContent: when(c.checked_at) }),
      el("td", { textContent: c.purpose === "health" ? "health check" : c.purpose }),
      el("td", {}, verdict), el("td", { className: "wrap", textContent: c.detail }));
    body.append(tr);
  }
  if (offset === 0 && !rows.length) body.append(el("tr", {}, el("td", { colSpan: 4, textContent: "No check yet." })));
  view.offset = offset + rows.length;
  view.more.hidden = rows.length < PAGE;
}

function plotWidth(plot) {
  return Math.max(Math.min(plot.clientWidth || 640, 900), 240);
}

async function plotFit(c) {
  view.plotNote.textContent = "Loading the fit…";
  const fit = await api(`/api/v1/stations/${view.station.id}/calibrations/${c.id}/fit`);
  if (view.chart) view.chart.destroy();
  view.chart = new uPlot({
    width: plotWidth(view.plot),
    height: 240,
    scales: { x: { time: false }, u: { range: [0, Math.max(...fit.u, 1) * 1.6] } },
    series: [
      { label: "t [s]" },
      { label: "measured y [°]", stroke: "#1f5fbf", width: 1.5, points: { show: false } },
      { label: "fitted model [°]", stroke: "#c2410c", width: 1.5, dash: [6, 4], points: { show: false } },
      { label: "input u", scale: "u", stroke: "#6b7280", width: 1, points: { show: false } },
    ],
    axes: [{ label: "t [s]" }, { label: "y [°]" }, { scale: "u", side: 1, label: "u", grid: { show: false } }],
  }, [fit.t_s, fit.measured_deg, fit.fitted_deg, fit.u], view.plot);
  view.plot.dataset.calibrationId = String(c.id);
  view.plot.dataset.points = String(fit.t_s.length);
  view.plot.setAttribute("aria-label",
    `${view.station.name}: measured angle and the fitted model of ${when(c.fitted_at)}, run #${fit.run_id}`);
  view.plotNote.textContent =
    `Run #${fit.run_id}, fitted ${when(c.fitted_at)}: k = ${c.k.toFixed(3)} °/(s·unit), ζ = ${c.zeta.toFixed(3)}, ` +
    `ωn = ${c.wn_rad_s.toFixed(1)} rad/s; RMS misfit ${fit.residual_rms_deg.toFixed(2)}°.`;
}
