// An evidence plot drawn from a run's stored data (GET /api/v1/worksheets/{id}/runs/{run}/data):
// "angle" shows the reference r and the angle y, "input" the motor power u.

import { api } from "./api.js";
import { Chart } from "./chart.js";

const cache = new Map();
const PLOTS = {
  angle: { yLabel: "angle [°]", series: [{ key: "r", label: "reference r", stroke: "#9aa3ae", dash: [6, 4] }, { key: "y_deg", label: "angle y", stroke: "#1f5fbf" }] },
  input: { yLabel: "u [power]", series: [{ key: "u", label: "input u", stroke: "#c2410c" }] },
};

function series(worksheetId, runId) {
  const key = `${worksheetId}/${runId}`;
  if (!cache.has(key)) cache.set(key, api(`/api/v1/worksheets/${worksheetId}/runs/${runId}/data`));
  return cache.get(key);
}

/** Draw run `runId`'s `plot` into `target` (replacing what was there); `height` in px. */
export async function evidencePlot(target, worksheetId, runId, plot, { height = 220 } = {}) {
  const spec = PLOTS[plot] || PLOTS.angle;
  target.dataset.runId = String(runId);
  target.dataset.plot = plot;
  target.dataset.ready = "false";
  try {
    const data = await series(worksheetId, runId);
    if (target.dataset.runId !== String(runId) || target.dataset.plot !== plot) return;
    const chart = new Chart(target, {
      title: `Run #${runId}: ${plot === "input" ? "motor power" : "angle and reference"}`,
      name: `run${runId}-${plot}`,
      height,
      yLabel: spec.yLabel,
      series: spec.series,
    });
    const cols = Object.fromEntries(spec.series.map((s) => [s.key, data.data[s.key] || []]));
    chart.setData(data.data.t_s, cols);
    target.dataset.ready = "true";
  } catch (err) {
    target.textContent = `Cannot draw run #${runId}: ${err.message}`;
  }
}
