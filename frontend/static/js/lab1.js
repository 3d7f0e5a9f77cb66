// Lab 1 after the run: fit k, ζ, ωn and the dead zone (POST /api/v1/fits), overlay the
// measurement with k/s and the third-order model (Fig. 3), let the student match ζ and ωn by
// hand with sliders (simulated here, on the measured input), and save the team's model.

import { api } from "./api.js";
import { Chart } from "./chart.js";
import { num, showWarnings } from "./format.js";
import { describeTeamModel, fetchTeamModel } from "./team-model.js";
import { rms, simulate } from "./zoh-model.js";

const $ = (id) => document.getElementById(id);
const SLIDERS = { k: "trial-k", zeta: "trial-zeta", wn_rad_s: "trial-wn", deadzone: "trial-deadzone" };
const SERIES = [
  { key: "y_deg", label: "measured y [°]", stroke: "#1c2430", width: 2 },
  { key: "y_integrator_deg", label: "k/s [°]", stroke: "#15803d", dash: [2, 4], width: 2 },
  { key: "y_model_deg", label: "fitted eq. 1 [°]", stroke: "#1f5fbf", dash: [8, 4], width: 2 },
  { key: "y_trial_deg", label: "your model [°]", stroke: "#c2410c", width: 1.5 },
  { key: "u", label: "input u", stroke: "#a3a3a3", width: 1, scale: "y2" },
];

let shown = null; // {run, data}: the run lab.js shows
let fit = null; // the FitOut being explored
let trial = null; // the slider model: the fit's plant, with what the student moved
let touched = false; // a slider moved since the fit
let chart = null;
let raf = 0;

function setState(state, text) {
  const el = $("fit-state");
  el.dataset.state = state;
  el.textContent = text;
}

document.addEventListener("lab:run", () => {
  shown = null;
  fit = null;
  $("fit-section").hidden = true;
});

document.addEventListener("lab:data", (event) => {
  shown = event.detail;
  const ok = shown.run.status === "completed" && (shown.data.data.u || []).length > 0;
  $("fit-section").hidden = !ok;
  $("fit-results").hidden = true;
  $("fit-error").hidden = true;
  $("fit-run-id").textContent = `#${shown.run.id}`;
  $("save-status").textContent = "";
  setState("none", "Not fitted");
});

function fitBody(extra = {}) {
  return {
    run_id: shown.run.id,
    fit_deadzone: $("fit-deadzone").checked,
    fixed_zeta: $("fit-fixed-zeta").checked ? 1 : null,
    ...extra,
  };
}

$("fit-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  if (!shown) return;
  const target = shown;
  $("fit").disabled = true;
  $("fit-error").hidden = true;
  setState("busy", "Fitting…");
  try {
    const result = await api("/api/v1/fits", { method: "POST", json: fitBody() });
    if (shown !== target) return;
    showFit(result);
    setState("done", "Fitted");
  } catch (err) {
    $("fit-error").textContent = err.message;
    $("fit-error").hidden = false;
    setState("error", "Fit failed");
  } finally {
    $("fit").disabled = false;
  }
});

function pm(value, sigma, fixedNote = "fixed") {
  if (sigma == null) return `${num(value)} (${fixedNote})`;
  return `${num(value)} ± ${num(sigma, 2)}`;
}

function areaText({ k, deadzone, n_pulses: n }) {
  const dz = deadzone != null ? `, dead zone ${num(deadzone)}` : "";
  return `k = ${num(k)}${dz} (${n} pulse${n === 1 ? "" : "s"})`;
}

function showFit(result) {
  fit = result;
  touched = false;
  $("fit-k").textContent = pm(fit.k, fit.sigma.k);
  $("fit-zeta").textContent = pm(fit.zeta, fit.sigma.zeta);
  $("fit-wn").textContent = pm(fit.wn_rad_s, fit.sigma.wn_rad_s);
  $("fit-deadzone-value").textContent = fit.deadzone_fitted
    ? pm(fit.deadzone, fit.sigma.deadzone)
    : `${num(fit.deadzone)} (not fitted)`;
  $("fit-rms").textContent = num(fit.residual_rms_deg, 3);
  $("fit-area").textContent = fit.area ? areaText(fit.area) : fit.area_error || "–";
  const an = fit.analytic;
  $("fit-analytic").textContent = an
    ? `k = ${num(an.k)}, ωn = 2/lag = ${num(an.wn_rad_s)} rad/s (lag ${num(an.lag_s, 3)} s)`
    : fit.analytic_error || "–";
  showWarnings($("fit-warnings"), fit.warnings);
  trial = { ...fit.plant };
  setSliders(trial);
  $("fit-curve-rms").textContent = num(rms(fit.series.y_model_deg, fit.series.y_deg), 3);
  $("fit-results").hidden = false;
  drawFit();
}

function setSliders(plant) {
  const k = $("trial-k");
  k.max = String(Math.max(15, Math.ceil(plant.k * 2)));
  for (const [name, id] of Object.entries(SLIDERS)) $(id).value = String(plant[name]);
}

function drawFit() {
  const s = fit.series;
  if (!chart) {
    chart = new Chart($("fit-plot"), {
      title: "Fig. 3: measured angle, k/s and the third-order model",
      name: `lab1-run${shown.run.id}-fig3`,
      series: SERIES,
      y2Label: "power u",
      height: 340,
    });
  }
  chart.opts.name = `lab1-run${shown.run.id}-fig3`;
  chart.setData(s.t_s, { y_deg: s.y_deg, y_integrator_deg: s.y_integrator_deg, y_model_deg: s.y_model_deg, u: s.u });
  zoom(false);
  updateTrial();
}

/** Simulate the slider model at full rate on the run's input; plot every stride-th sample and
 * compare it with the measurement where the fitted model is compared too (the plotted points). */
function updateTrial() {
  raf = 0;
  for (const [name, id] of Object.entries(SLIDERS)) $(`${id}-value`).textContent = num(trial[name], 4);
  const y = simulate(shown.data.data.u, trial, fit.ts_s, fit.offset_deg);
  const { stride, t_s: t, y_deg: measured } = fit.series;
  const shownY = stride === 1 ? y : Float64Array.from(t, (_, i) => y[i * stride]);
  $("trial-rms").textContent = num(rms(shownY, measured), 3);
  chart.setColumn("y_trial_deg", shownY);
}

for (const [name, id] of Object.entries(SLIDERS)) {
  $(id).addEventListener("input", () => {
    if (!fit) return;
    touched = true;
    trial[name] = Number($(id).value);
    if (!raf) raf = requestAnimationFrame(updateTrial); // one simulation per frame while dragging
  });
}

$("trial-reset").addEventListener("click", () => {
  if (!fit) return;
  touched = false;
  trial = { ...fit.plant };
  setSliders(trial);
  updateTrial();
});

function zoom(rise) {
  $("zoom-all").setAttribute("aria-pressed", String(!rise));
  $("zoom-rise").setAttribute("aria-pressed", String(rise));
  if (!rise) return chart.zoomX(null);
  const { t_s: t, u } = fit.series;
  const on = u.findIndex((v) => v !== 0);
  if (on < 0) return chart.zoomX(null);
  const off = u.findIndex((v, i) => i > on && v !== u[on]);
  const tOn = t[on];
  const tOff = off > 0 ? t[off] : t.at(-1);
  return chart.zoomX([tOn + 0.2 * (tOff - tOn), Math.min(tOff + 0.5, t.at(-1))]); // Fig. 3b: [0.5, 3] s
}

$("zoom-all").addEventListener("click", () => fit && zoom(false));
$("zoom-rise").addEventListener("click", () => fit && zoom(true));

$("save-model").addEventListener("click", async () => {
  if (!fit || !shown) return;
  const status = $("save-status");
  const button = $("save-model");
  button.disabled = true;
  status.textContent = "Saving…";
  try {
    const saved = touched ? await saveTrial() : (await saveFit()).saved_model;
    status.textContent = `Saved as your team's model #${saved.id}.`;
    showTeamModel(saved);
  } catch (err) {
    status.textContent = `Not saved: ${err.message}`;
  } finally {
    button.disabled = false;
  }
});

function saveFit() {
  const note = `Lab 1 fit of run #${shown.run.id}`;
  return api("/api/v1/fits", { method: "POST", json: fitBody({ save: true, note }) });
}

function saveTrial() {
  const body = {
    plant: { ...trial },
    source_run_id: shown.run.id,
    note: `Lab 1 trial and error on run #${shown.run.id}`,
  };
  if (shown.run.team_id != null) body.team_id = shown.run.team_id;
  return api("/api/v1/models/team", { method: "PUT", json: body });
}

function showTeamModel(model) {
  const el = $("team-model");
  el.textContent = describeTeamModel(model);
  el.dataset.modelId = model ? String(model.id) : "";
}

fetchTeamModel().then(showTeamModel, (err) => {
  $("team-model").textContent = `Cannot read it: ${err.message}`;
});
