// Lab 1 after the run: fit k, ζ, ωn and the dead zone (POST /api/v1/fits), overlay the
// measurement with k/s and the third-order model (Fig. 3, the input u on its own plot below),
// let the student match ζ and ωn by hand with sliders (simulated here, on the measured input),
// and save the team's model.
//
// One fit error, one definition (the server's residual_rms_deg): the RMS of model − measured
// angle over every sample, the measured angle corrected as the fit uses it (readings + 0.5°
// after the first motion: the encoder truncates), the model with the fit's angle offset. The
// sliders' error is computed the same way, so at the fit it is the table's number.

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
  { key: "y_model_deg", label: "fitted model [°]", stroke: "#1f5fbf", dash: [8, 4], width: 2 },
  { key: "y_trial_deg", label: "your model [°]", stroke: "#c2410c", width: 1.5 },
];
const INPUT_SERIES = [{ key: "u", label: "input u [power]", stroke: "#d9480f", width: 1.5, step: true }];

let shown = null; // {run, data}: the run lab.js shows
let fit = null; // the FitOut being explored
let trial = null; // the slider model: the fit's plant, with what the student moved
let touched = false; // a slider moved since the fit
let measured = null; // the full-rate measured angle as the fit compares it (see the top)
let chart = null;
let inputChart = null;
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

/** The number of different non-zero pulse heights |u| in a run's input. */
function pulseHeights(u) {
  return new Set(u.filter((v) => v !== 0 && Number.isFinite(v)).map(Math.abs)).size;
}

/** Fit the dead zone by default only when the run can tell it from k (two pulse heights). */
function chooseDeadzone(u) {
  const two = pulseHeights(u) >= 2;
  $("fit-deadzone").checked = two;
  $("fit-deadzone-why").textContent = two
    ? "(this run has two pulse heights)"
    : "(needs two pulse heights: this run has one)";
}

/** The measured angle as the fit compares it: relative to the first sample, + 0.5° after the
 * first non-zero input (app/labs/run_data.py, LabRun.corrected_angle). */
function correctedAngle(y, u) {
  const first = u.findIndex((v) => v !== 0);
  const shift = (i) => (first >= 0 && i > first ? 0.5 : 0);
  return Float64Array.from(y, (v, i) => (v == null ? NaN : v - y[0] + shift(i))); // null: a gap
}

document.addEventListener("lab:data", (event) => {
  shown = event.detail;
  const u = shown.data.data.u || [];
  const ok = shown.run.status === "completed" && u.length > 0;
  if (ok) chooseDeadzone(u);
  $("fit-section").hidden = !ok;
  $("fit-results").hidden = true;
  $("fit-error").hidden = true;
  $("fit-run-id").textContent = `#${shown.run.id}`;
  $("save-status").textContent = "";
  setState("none", "Not fitted");
});

/** The friction model fits its own dead zone (the Coulomb level): the dead-zone option is the
 * linear model's; ζ = 1 may be assumed in either. */
function showModelOptions() {
  const linear = $("fit-model").value === "linear";
  $("fit-deadzone").disabled = !linear;
}
$("fit-model").addEventListener("change", showModelOptions);
showModelOptions();

function fitBody(extra = {}) {
  const linear = $("fit-model").value === "linear";
  return {
    run_id: shown.run.id,
    model: $("fit-model").value,
    fit_deadzone: linear && $("fit-deadzone").checked,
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

function pm(value, sigma, fixedNote = "fixed", interval = null) {
  if (sigma == null) return `${num(value)} (${fixedNote})`;
  const range = interval ? ` (95 %: ${num(interval.low, 3)} to ${num(interval.high, 3)})` : "";
  return `${num(value)} ± ${num(sigma, 2)}${range}`;
}

/** ωn by the free fit, the fit with ζ = 1 and 2/lag, with their spread. */
function methodsText(methods) {
  const named = [
    ["fit, ζ free", methods.free_fit],
    ["fit, ζ = 1", methods.zeta_fixed],
    ["2/lag", methods.lag],
  ].filter(([, value]) => value != null);
  if (!named.length) return "–";
  const list = named.map(([name, value]) => `${name} ${num(value, 3)}`).join(", ");
  const spread = methods.spread != null ? ` (spread ${num(methods.spread * 100, 2)} %)` : "";
  return list + spread;
}

function areaText({ k, deadzone, n_pulses: n }) {
  const dz = deadzone != null ? `, dead zone ${num(deadzone)}` : "";
  return `k = ${num(k)}${dz} (${n} pulse${n === 1 ? "" : "s"})`;
}

function showFit(result) {
  fit = result;
  touched = false;
  const iv = fit.intervals;
  $("fit-k").textContent = pm(fit.k, fit.sigma.k, "fixed", iv.k);
  $("fit-zeta").textContent = pm(fit.zeta, fit.sigma.zeta, "fixed", iv.zeta);
  $("fit-wn").textContent = pm(fit.wn_rad_s, fit.sigma.wn_rad_s, "fixed", iv.wn_rad_s);
  $("fit-wn-methods").textContent = methodsText(fit.wn_methods);
  $("fit-deadzone-value").textContent = fit.deadzone_fitted
    ? pm(fit.deadzone, fit.sigma.deadzone)
    : `${num(fit.deadzone)} (not fitted)`;
  $("fit-rms").textContent = num(fit.residual_rms_deg, 3);
  $("fit-curve-rms").textContent = num(fit.residual_rms_deg, 3);
  $("fit-area").textContent = fit.area ? areaText(fit.area) : fit.area_error || "–";
  const an = fit.analytic;
  $("fit-analytic").textContent = an
    ? `k = ${num(an.k)}, ωn = 2/lag = ${num(an.wn_rad_s)} rad/s (lag ${num(an.lag_s, 3)} s)`
    : fit.analytic_error || "–";
  showWarnings($("fit-warnings"), fit.warnings);
  trial = { ...fit.plant };
  setSliders(trial);
  measured = correctedAngle(shown.data.data.y_deg, shown.data.data.u);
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
      height: 300,
    });
    inputChart = new Chart($("fit-input-plot"), {
      title: "Fig. 3a: the input u, the motor power",
      name: `lab1-run${shown.run.id}-input`,
      series: INPUT_SERIES,
      yLabel: "power u",
      height: 180,
    });
  }
  chart.opts.name = `lab1-run${shown.run.id}-fig3`;
  inputChart.opts.name = `lab1-run${shown.run.id}-input`;
  chart.setData(s.t_s, { y_deg: s.y_deg, y_integrator_deg: s.y_integrator_deg, y_model_deg: s.y_model_deg });
  inputChart.setData(s.t_s, { u: s.u });
  zoom(false);
  updateTrial();
}

/** Simulate the slider model at full rate on the run's input, with the fit's angle offset;
 * its error is the fit's (see the top), and every stride-th sample is plotted. */
function updateTrial() {
  raf = 0;
  for (const [name, id] of Object.entries(SLIDERS)) $(`${id}-value`).textContent = num(trial[name], 4);
  const y = simulate(shown.data.data.u, trial, fit.ts_s, fit.offset_deg);
  const { stride, t_s: t } = fit.series;
  const shownY = stride === 1 ? y : Float64Array.from(t, (_, i) => y[i * stride]);
  $("trial-rms").textContent = num(rms(y, measured), 3);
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

/** The time window of Fig. 3b (the first pulse's ramp: [0.5, 3] s in the paper), or null. */
function riseWindow() {
  const { t_s: t, u } = fit.series;
  const on = u.findIndex((v) => v !== 0);
  if (on < 0) return null;
  const off = u.findIndex((v, i) => i > on && v !== u[on]);
  const tOn = t[on];
  const tOff = off > 0 ? t[off] : t.at(-1);
  return [tOn + 0.2 * (tOff - tOn), Math.min(tOff + 0.5, t.at(-1))];
}

function zoom(rise) {
  $("zoom-all").setAttribute("aria-pressed", String(!rise));
  $("zoom-rise").setAttribute("aria-pressed", String(rise));
  const range = rise ? riseWindow() : null;
  chart.zoomX(range);
  inputChart.zoomX(range);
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

/** The team's model; without a team (an instructor) there is none to ask for: asking would be
 * refused (422), an error in the browser's console on every visit. */
async function loadTeamModel() {
  const me = await api("/api/v1/me");
  return me.team_ids.length ? fetchTeamModel() : undefined;
}

loadTeamModel().then(showTeamModel, (err) => {
  $("team-model").textContent = `Cannot read it: ${err.message}`;
});

// The fit table's terms explain themselves on hover and on focus; Escape hides the explanation.
for (const term of document.querySelectorAll("#fit-table .term")) {
  term.addEventListener("keydown", (event) => {
    if (event.key === "Escape") term.dataset.dismissed = "true";
  });
  term.addEventListener("blur", () => delete term.dataset.dismissed);
}
