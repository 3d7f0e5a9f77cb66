// Lab 2: a PID design (POST /api/v1/designs/pid) with several gain sets predicted on a ramp
// (Fig. 5), its stability facts next to the continuous loop's, and the design run on a motor
// with the measurement over the prediction (Fig. 7).

import { api, ApiError } from "./api.js";
import { Chart, PALETTE, resampleHeld } from "./chart.js";
import {
  linkContinuous,
  markStale,
  numberOf,
  PlantPicker,
  plantUsed,
  sampleTime,
  stationNamer,
} from "./design-form.js";
import { clearErrors, showError } from "./form-errors.js";
import { complex, num, poles, showWarnings } from "./format.js";
import { GainSets, PRESETS } from "./gain-sets.js";
import { MotorPanel } from "./motor-panel.js";
import { chosenStation, keepStationsFresh, twinChoice } from "./stations.js";

const $ = (id) => document.getElementById(id);
const form = $("design-form");
const picker = new PlantPicker($("plant-picker"));
const gainSets = new GainSets($("gain-sets").tBodies[0], $("add-gains"));
const resultCards = [$("facts-card"), $("fig5-card"), $("ts-card")];
let last = null; // {body, design}: the last prediction

linkContinuous($("ts_ms"), $("ts-continuous"));

function gainsText({ kp, ki, kd }) {
  return `kp ${num(kp)}, ki ${num(ki)}, kd ${num(kd)}`;
}

function designBody() {
  const tsMs = sampleTime($("ts_ms"), $("ts-continuous"));
  return {
    plant: picker.plant(),
    kp: numberOf($("kp")),
    ki: numberOf($("ki")) ?? 0,
    kd: numberOf($("kd")) ?? 0,
    filter_rad_s: numberOf($("filter_rad_s")),
    ts_ms: tsMs,
    reference: { kind: "ramp", slope_per_s: numberOf($("slope")) },
    duration_s: numberOf($("duration_s")),
    compare: gainSets.values(),
    compare_continuous: tsMs !== null,
    omit: ["root_locus", "bode", "compare.continuous"], // not drawn here: a lighter reply
  };
}

async function predict() {
  clearErrors(form, $("form-error"));
  form.dataset.state = "busy"; // "ready" once everything below is shown (tests wait for it)
  $("predict").disabled = true;
  const body = designBody();
  try {
    const design = await api("/api/v1/designs/pid", { method: "POST", json: body });
    last = { body, design };
    show(design, body);
    form.dataset.state = "ready";
  } catch (err) {
    showError(form, $("form-error"), err, { plain: true });
    refused(err);
    form.dataset.state = "error";
  } finally {
    $("predict").disabled = false;
  }
}

/** A refused input (or no answer): the verdict says so, and what is still shown is marked as
 * the last design's. */
function refused(err) {
  const verdict = $("verdict");
  verdict.dataset.stable = "";
  const what = last ? ` What is shown is still ${gainsText(last.design)}, the last design predicted.` : "";
  const why = err instanceof ApiError && err.status === 422 ? "correct the marked input and predict again" : err.message;
  verdict.textContent = `Not predicted: ${why}.${what}`;
  if (last) markStale(resultCards, `Out of date: the prediction of ${gainsText(last.design)}, not of the input now in the form.`);
}

form.addEventListener("submit", (event) => {
  event.preventDefault();
  predict();
});

function preset(name) {
  const { main, others } = PRESETS[name];
  for (const [k, v] of Object.entries(main)) $(k).value = String(v);
  gainSets.set(others);
  predict();
}
$("preset-5a").addEventListener("click", () => preset("fig5a"));
$("preset-5b").addEventListener("click", () => preset("fig5b"));

// ---- the facts -------------------------------------------------------------------------------

function critical(value, omega, reason) {
  if (value == null) return reason || "none";
  return omega != null ? `${num(value)} (oscillates at ${num(omega, 4)} rad/s)` : num(value);
}

function gainMargin(f) {
  if (!f.stable) return "none (margins describe a stable loop; this one is unstable)";
  if (f.gain_margin == null) return "infinite (the phase never reaches −180°)";
  return `${num(f.gain_margin)} (${num(f.gain_margin_db, 4)} dB) at ${num(f.gm_omega_rad_s, 4)} rad/s`;
}

function phaseMargin(f) {
  if (!f.stable) return "none (margins describe a stable loop; this one is unstable)";
  if (f.phase_margin_deg == null) return "infinite (|L| never crosses 1)";
  return `${num(f.phase_margin_deg, 4)}° at ${num(f.pm_omega_rad_s, 4)} rad/s`;
}

function rampError(f, slope) {
  const e = f.ramp_error_per_slope;
  if (e == null) return f.stable ? "– (no kp)" : "– (unstable)";
  if (e === 0) return "0 (the integrator tracks the ramp)";
  return `${num(e)} s (${num(e * slope, 4)}° behind ${num(slope)}°/s)`;
}

/** The kp interval of a stable loop at the design's ki and kd: "0 < kp < 6.964". */
function kpRange(f) {
  const lower = f.kp_stable_min;
  const upper = f.kp_critical;
  if (upper != null) return `${lower != null ? num(lower) : "0"} < kp < ${num(upper)}`;
  if (lower != null) return `kp > ${num(lower)}`;
  return f.kp_critical_reason === "unstable for every gain" ? "none: unstable for every kp" : "every kp > 0";
}

const FACT_ROWS = ["poles", "slowest", "kp_critical", "kp_range", "ki_critical", "gm", "pm", "ramp"];

function fillFacts(suffix, f, slope) {
  const set = (row, text) => {
    $(`fact-${row}-${suffix}`).textContent = text;
  };
  set("stable", f ? (f.stable ? "stable" : "unstable") : "–");
  if (!f) return FACT_ROWS.forEach((r) => set(r, "–"));
  $(`fact-stable-${suffix}`).dataset.stable = String(f.stable);
  set("poles", `${poles(f.closed_loop_poles, 4)} (${f.pole_plane}-plane)`);
  set("slowest", complex(f.slowest_pole_s, 4));
  set("kp_critical", critical(f.kp_critical, f.kp_critical_omega_rad_s, f.kp_critical_reason));
  set("kp_range", kpRange(f));
  set("ki_critical", critical(f.ki_critical, f.ki_critical_omega_rad_s, f.ki_critical_reason));
  set("gm", gainMargin(f));
  set("pm", phaseMargin(f));
  set("ramp", rampError(f, slope));
}

function showCompare(design, slope) {
  const rows = design.compare.map((c) => {
    const tr = document.createElement("tr");
    for (const text of [gainsText(c), c.stable ? "stable" : "unstable", rampError(c, slope)]) {
      const td = document.createElement("td");
      td.textContent = text;
      tr.append(td);
    }
    return tr;
  });
  $("compare-table").tBodies[0].replaceChildren(...rows);
  $("compare-table").hidden = rows.length === 0;
}

function show(design, body) {
  markStale(resultCards, null);
  const slope = body.reference.slope_per_s;
  const verdict = $("verdict");
  verdict.textContent = design.verdict.charAt(0).toUpperCase() + design.verdict.slice(1);
  verdict.dataset.stable = String(design.stable);
  $("plant-used").textContent = plantUsed(design.plant, picker.source());
  $("facts-main-head").textContent =
    design.ts_ms == null ? "continuous" : `Ts = ${design.ts_ms} ms (zoh plant, Tustin PID)`;
  fillFacts("main", design, slope);
  fillFacts("cont", design.continuous, slope);
  $("facts-cont-head").hidden = !design.continuous;
  for (const td of document.querySelectorAll('[id$="-cont"]')) td.hidden = !design.continuous;
  showCompare(design, slope);
  showWarnings($("design-warnings"), design.warnings);
  showNote($("verdict-note"), design.notes, "limit_cycle");
  showNote($("ts-encoder-note"), design.notes, "encoder_masks_ts");
  drawFig5(design);
  drawTs(design);
  motor.setPrediction(design.ts_ms == null ? null : design.prediction, `predicted y [°] (${gainsText(design)})`);
  $("motor-hint").textContent = design.ts_ms == null
    ? "A continuous design cannot run on a motor: choose a sample period and predict again."
    : `Runs ${gainsText(design)} at Ts = ${design.ts_ms} ms on a ${num(slope)}°/s ramp for ${num(body.duration_s)} s.`;
}

/** The API's note `code` (how the design looks on the motor) in `el`, hidden when absent. */
function showNote(el, notes, code) {
  const note = (notes || []).find((n) => n.code === code);
  el.textContent = note ? note.message : "";
  el.hidden = !note;
}

// ---- the plots -------------------------------------------------------------------------------

/** Unstable responses would flatten the others: keep the y axis near the reference. */
function nearReference(r) {
  let lo = Infinity;
  let hi = -Infinity;
  for (const v of r || []) {
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  if (!(lo <= hi)) return null;
  const span = Math.max(hi - lo, 1);
  return [lo - 0.75 * span, hi + 0.75 * span];
}

const fig5 = { chart: null, r: null };
const tsPlot = { chart: null, r: null };

function chartFor(holder, target, options) {
  const yClamp = () => nearReference(holder.r);
  if (!holder.chart) holder.chart = new Chart(target, { ...options, yClamp });
  else holder.chart.build(options.series);
  return holder.chart;
}

function drawFig5(design) {
  const p = design.prediction;
  const designs = [design, ...design.compare];
  const series = [
    { key: "r", label: "reference r [°]", stroke: "#374151", dash: [4, 4], width: 1.5 },
    ...designs.map((d, i) => ({
      key: `y${i}`,
      label: `${gainsText(d)}${d.stable ? "" : " (unstable)"}`,
      stroke: PALETTE[i % PALETTE.length],
      width: i === 0 ? 2.25 : 1.5,
      step: design.ts_ms != null,
    })),
  ];
  fig5.r = p.r;
  const title = "Predicted ramp responses (Fig. 5)";
  const chart = chartFor(fig5, $("fig5-plot"), { title, name: "lab2-fig5-ramp", series });
  const cols = { r: p.r };
  designs.forEach((d, i) => {
    cols[`y${i}`] = d.prediction.y_deg;
  });
  chart.setData(p.t_s, cols);
}

function drawTs(design) {
  const c = design.continuous;
  const cont = c ? c.prediction : design.prediction;
  const series = [
    { key: "r", label: "reference r [°]", stroke: "#374151", dash: [4, 4], width: 1.5 },
    { key: "y_cont", label: "continuous y [°]", stroke: PALETTE[0], width: 2 },
  ];
  if (c) {
    series.push({ key: "y_disc", label: `Ts = ${design.ts_ms} ms y [°]`, stroke: PALETTE[1], width: 2, step: true });
  }
  tsPlot.r = cont.r;
  const options = { title: "Continuous versus discrete", name: "lab2-continuous-vs-discrete", series };
  const chart = chartFor(tsPlot, $("ts-plot"), options);
  const cols = { r: cont.r, y_cont: cont.y_deg };
  if (c) cols.y_disc = resampleHeld(design.prediction.t_s, design.prediction.y_deg, cont.t_s);
  chart.setData(cont.t_s, cols);
  $("ts-note").textContent = c
    ? "Same gains, the continuous loop against the sampled one (zoh plant): kp critical " +
      `${num(c.kp_critical)} → ${num(design.kp_critical)}.`
    : "The design is continuous: choose a sample period to compare.";
}

// ---- the motor -------------------------------------------------------------------------------

function runBody() {
  if (!last || last.design.ts_ms == null) {
    throw new Error("Predict a design with a sample period first: the motor runs the discrete controller.");
  }
  const { body, design } = last;
  return {
    station_id: chosenStation($("station")),
    simulate: twin.checked(),
    ts_ms: design.ts_ms,
    duration_s: body.duration_s,
    reference: body.reference,
    label: `Lab 2: ${gainsText(design)}`,
    controller: { kind: "pid", kp: design.kp, ki: design.ki, kd: design.kd, filter_rad_s: body.filter_rad_s },
  };
}

const motor = new MotorPanel($("motor"), {
  name: "lab2-fig7-motor",
  title: "Measured and predicted ramp response (Fig. 7)",
  body: runBody,
  label: () => (last ? gainsText(last.design) : ""),
  stationName: stationNamer($("station")),
});

const twin = twinChoice($("station"));
keepStationsFresh($("station"), 5000, (found) => twin.update(found));
gainSets.set(PRESETS.fig5a.others);
picker.ready.then(predict);
