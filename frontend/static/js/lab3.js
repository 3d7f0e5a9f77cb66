// Lab 3: the state-space design (POST /api/v1/designs/state-space) with its matrices, poles,
// gains and warnings, and the three experiments of Fig. 11 (γ = 10, γ = 0.84, K = 0), each
// predicted and run on a motor with the measurement over the prediction.

import { api, ApiError } from "./api.js";
import { Chart, PALETTE } from "./chart.js";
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
import { matrixTable, num, poles, showWarnings, vector } from "./format.js";
import { GammaExperiment } from "./lab3-gamma.js";
import { MotorPanel } from "./motor-panel.js";
import { chosenStation, keepStationsFresh, twinChoice } from "./stations.js";

const $ = (id) => document.getElementById(id);
const form = $("design-form");
const picker = new PlantPicker($("plant-picker"));
const SS = "/api/v1/designs/state-space";
const LETTERS = ["a", "b", "c"];
let last = null; // {body, design}: the last computed design (experiment (a))

linkContinuous($("ts_ms"), $("ts-continuous"));

function designBody() {
  return {
    plant: picker.plant(),
    ts_ms: sampleTime($("ts_ms"), $("ts-continuous")),
    zeta_cl: numberOf($("zeta_cl")),
    wn_cl_rad_s: numberOf($("wn_cl_rad_s")),
    p: numberOf($("p")),
    gamma: numberOf($("gamma")),
    estimator: $("estimator").value,
    reference: {
      kind: "pulse",
      amplitude: numberOf($("amplitude")),
      width_s: numberOf($("width_s")),
      period_s: numberOf($("period_s")),
    },
    duration_s: numberOf($("duration_s")),
  };
}

async function compute() {
  clearErrors(form, $("form-error"));
  form.dataset.state = "busy"; // "ready" once everything below is shown (tests wait for it)
  $("compute").disabled = true;
  const body = designBody();
  try {
    const design = await api(SS, { method: "POST", json: body });
    last = { body, design };
    show(design);
    await experiments(body, design);
    await gamma.update(body, design).catch((err) => ($("gamma-hint").textContent = `Not computed: ${err.message}`));
    form.dataset.state = "ready";
  } catch (err) {
    showError(form, $("form-error"), err, { plain: true });
    refused(err);
    form.dataset.state = "error";
  } finally {
    $("compute").disabled = false;
  }
}

function poleText(body) {
  return `ζ̄ = ${num(body.zeta_cl)}, ω̄n = ${num(body.wn_cl_rad_s)}, p = ${num(body.p)}, γ = ${num(body.gamma)}`;
}

/** A refused input (or no answer): the verdict says so, and what is still shown is marked as
 * the last design's. */
function refused(err) {
  const verdict = $("verdict");
  verdict.dataset.stable = "";
  const what = last ? ` What is shown is still the last design computed (${poleText(last.body)}).` : "";
  const why = err instanceof ApiError && err.status === 422 ? "correct the marked input and compute again" : err.message;
  verdict.textContent = `Not computed: ${why}.${what}`;
  if (!last) return;
  const cards = [$("design-card"), $("pred-card"), ...LETTERS.map((l) => $(`exp-${l}`)), ...gamma.sections()];
  markStale(cards, `Out of date: from the last design computed (${poleText(last.body)}), not from the input now in the form.`);
}

form.addEventListener("submit", (event) => {
  event.preventDefault();
  compute();
});

// ---- the design ------------------------------------------------------------------------------

function matrices(target, entries) {
  const items = [];
  for (const [name, rows] of entries) {
    if (!rows) continue;
    const figure = document.createElement("figure");
    figure.className = "matrix-figure";
    const caption = document.createElement("figcaption");
    caption.textContent = name;
    figure.append(caption, matrixTable(rows, name, 6));
    items.push(figure);
  }
  target.replaceChildren(...items);
}

function margins(d) {
  if (!d.stable) return "no margins (margins describe a stable loop; this one is unstable)";
  const gm = d.gain_margin == null ? "infinite" : `${num(d.gain_margin, 4)} (${num(d.gain_margin_db, 3)} dB)`;
  const pm = d.phase_margin_deg == null ? "infinite" : `${num(d.phase_margin_deg, 4)}°`;
  const os = d.overshoot_pct == null ? "" : `, step overshoot ${num(d.overshoot_pct, 3)} %`;
  return `gain margin ${gm}, phase margin ${pm}${os}`;
}

function show(d) {
  markStale([$("design-card"), $("pred-card")], null);
  const verdict = $("verdict");
  verdict.textContent = d.verdict.charAt(0).toUpperCase() + d.verdict.slice(1);
  verdict.dataset.stable = String(d.stable);
  $("plant-used").textContent = plantUsed(d.plant, picker.source());
  showWarnings($("design-warnings"), d.warnings);
  $("ss-K").textContent = vector(d.K, 6);
  $("ss-kp").textContent = num(d.kp, 7);
  $("ss-L").textContent = d.L ? `${vector(d.L, 6)}ᵀ (${d.estimator} form)` : "no estimator";
  $("ss-ktotal").textContent = vector(d.k_total, 6);
  $("ss-margins").textContent = margins(d);
  $("ss-step").textContent =
    d.overshoot_pct == null
      ? "no figures (the loop is unstable)"
      : `overshoot ${num(d.overshoot_pct, 3)} %, rise (10–90 %) ${num(d.rise_s, 3)} s, settling (1 %) ${num(d.settling_s, 3)} s`;
  showSaturation(d);
  matrices($("continuous-matrices"), [["F", d.F], ["G", d.G], ["H", d.H_continuous]]);
  const discrete = d.ts_ms != null;
  $("discrete-title").textContent = discrete
    ? `Discrete model at Ts = ${d.ts_ms} ms (zoh)`
    : "Discrete model: none (continuous design)";
  matrices($("discrete-matrices"), discrete ? [["Φ", d.Phi], ["Γ", d.Gamma], ["H", d.H]] : []);
  $("poles-s").textContent = poles(d.desired_poles_s);
  $("poles-z").textContent = d.desired_poles_z ? poles(d.desired_poles_z) : "–";
  $("char-label").textContent = discrete ? "β (eq. 5)" : "α (eq. 3)";
  $("poles-char").textContent = vector(discrete ? d.beta : d.alpha, 8);
  $("est-s").textContent = d.estimator_poles_s ? poles(d.estimator_poles_s) : "–";
  $("est-z").textContent = d.estimator_poles_z ? poles(d.estimator_poles_z) : "–";
  $("poles-loop").textContent = `${poles(d.closed_loop_poles, 4)} (${d.pole_plane}-plane)`;
  drawPrediction(d);
}

/** The prediction's saturation facts, and the pulse note in words a student understands. */
function showSaturation(d) {
  const s = d.prediction.saturation;
  const note = $("pulse-note");
  if (!s) {
    $("ss-saturation").textContent = "–";
    return;
  }
  const largest = s.largest_linear_step;
  const share = `${num(100 * s.share_at_limit, 3)} % of the predicted samples at ±${num(s.u_max)}`;
  $("ss-saturation").textContent =
    largest == null ? share : `${share}; the largest step that stays linear is ${num(largest, 3)}°`;
  const step = s.reference_step;
  const designed = d.overshoot_pct == null ? "" : ` (${num(d.overshoot_pct, 3)} % overshoot)`;
  note.dataset.saturated = String(largest != null && step > largest);
  if (largest == null) {
    note.textContent = "";
  } else if (step > largest) {
    note.textContent =
      `A ${num(step)}° step asks the controller for about kp·${num(step)} ≈ ${num(d.kp * step, 3)} power ` +
      `units at the edge, and the motor gets at most ±${num(s.u_max)}: the command is clipped ` +
      `(${share}). The motor then accelerates as hard as it can, not as designed: the response ` +
      `rises more slowly and overshoots less than the design's${designed}, so it hides what the ` +
      `poles do. Steps up to ${num(largest, 3)}° stay linear.`;
  } else {
    note.textContent =
      `${num(step)}° stays linear: steps up to ${num(largest, 3)}° keep the power within ` +
      `±${num(s.u_max)}, so the run shows the designed response${designed}. Its overshoot is ` +
      `${num((step * (d.overshoot_pct ?? 0)) / 100, 2)}°: read it with the encoder's 1° steps in mind.`;
  }
}

const PRESETS = {
  "preset-linear": { amplitude: "10", width_s: "1.5", period_s: "3" },
  "preset-paper": { amplitude: "90", width_s: "1.5", period_s: "3" },
};
for (const [id, values] of Object.entries(PRESETS)) {
  $(id).addEventListener("click", () => {
    for (const [field, value] of Object.entries(values)) $(field).value = value;
    compute();
  });
}

let predChart = null;

function drawPrediction(d) {
  const p = d.prediction;
  const series = [
    { key: "r", label: "reference r [°]", stroke: "#374151", dash: [4, 4], width: 1.5 },
    { key: "y", label: "predicted y [°]", stroke: PALETTE[0], width: 2 },
  ];
  if (p.u) series.push({ key: "u", label: "predicted u", stroke: "#a3a3a3", width: 1, scale: "y2" });
  if (!predChart) {
    const options = { title: "Predicted response", name: "lab3-prediction", series, y2Label: "power u" };
    predChart = new Chart($("pred-plot"), options);
  } else {
    predChart.build(series);
  }
  predChart.setData(p.t_s, { r: p.r, y: p.y_deg, u: p.u });
}

// ---- the experiments of Fig. 11 ----------------------------------------------------------------

const EXPERIMENTS = {
  a: { gamma: (body) => body.gamma, ofo: false },
  b: { gamma: () => numberOf($("exp-b-gamma")), ofo: false },
  c: { gamma: () => null, ofo: true },
};
const panels = {};
const plans = {}; // letter → {body, design}

function variant(body, letter) {
  const e = EXPERIMENTS[letter];
  return { ...body, gamma: e.gamma(body), output_feedback_only: e.ofo };
}

function summary(d) {
  const verdict = d.stable ? "stable" : "unstable";
  return `K = ${vector(d.K, 4)}, kp = ${num(d.kp, 5)}; ${verdict}; ${margins(d)}.`;
}

/** Show experiment `letter`'s design `d` (for request `body`) and make it the one it runs. */
function setPlan(letter, body, d) {
  plans[letter] = { body, design: d };
  const section = $(`exp-${letter}`);
  markStale([section], null);
  section.querySelector('[data-role="summary"]').textContent = summary(d);
  const label = `predicted y [°] (${d.stable ? "stable" : "unstable"})`;
  panels[letter].setPrediction(d.ts_ms != null ? d.prediction : null, label);
}

async function experiments(body, design) {
  $("exp-a-gamma").textContent = num(body.gamma);
  const discrete = design.ts_ms != null;
  $("exp-hint").textContent = discrete
    ? `Each run follows the pulse reference for ${num(body.duration_s)} s at Ts = ${design.ts_ms} ms.`
    : "A continuous design cannot run on a motor: choose a sample period and compute again.";
  setPlan("a", variant(body, "a"), design);
  const c = variant(body, "c");
  const [designC] = await Promise.all([
    api(SS, { method: "POST", json: c }),
    designB().catch(() => null), // a refused γ of (b) is shown beside (b)'s own field
  ]);
  setPlan("c", c, designC);
}

let pendingB = null; // {key, promise}: experiment (b)'s design for the γ typed last

/**
 * Experiment (b)'s design for the γ in its field now, asked once per γ and design. Refused:
 * the reason shows beside (b)'s own γ field, (b)'s last prediction is marked out of date, and
 * the promise rejects with a sentence for the motor panel.
 */
function designB() {
  if (!last) return Promise.reject(new Error("Compute a discrete design first."));
  const body = variant(last.body, "b");
  const key = JSON.stringify(body);
  if (pendingB && pendingB.key === key) return pendingB.promise;
  clearErrors($("exp-b"), $("exp-b-error"));
  const promise = api(SS, { method: "POST", json: body }).then(
    (d) => {
      if (pendingB?.promise === promise) setPlan("b", body, d);
      return d;
    },
    (err) => {
      if (pendingB?.promise === promise) refusedB(err);
      if (!(err instanceof ApiError && err.status === 422)) throw err;
      throw new Error("Not run: the γ of experiment (b) was refused (see beside it).");
    },
  );
  pendingB = { key, promise };
  return promise;
}

function refusedB(err) {
  showError($("exp-b"), $("exp-b-error"), err, { plain: true });
  if (!$("exp-b-gamma-error").hidden) $("exp-b-error").hidden = true; // the field says it all
  const shown = plans.b ? `γ = ${num(plans.b.body.gamma)}` : null;
  markStale([$("exp-b")], shown ? `Out of date: the prediction of ${shown}, not of the refused γ.` : null);
}

function runBody(letter) {
  const plan = plans[letter];
  if (!plan || plan.design.ts_ms == null) throw new Error("Compute a discrete design first.");
  const { body, design } = plan;
  const controller = {
    kind: "state_space",
    zeta_cl: body.zeta_cl,
    wn_cl_rad_s: body.wn_cl_rad_s,
    p: body.p,
    gamma: body.gamma,
    estimator: body.estimator,
    output_feedback_only: body.output_feedback_only,
    plant: body.plant,
  };
  return {
    station_id: chosenStation($("station")),
    simulate: twin.checked(),
    ts_ms: design.ts_ms,
    duration_s: body.duration_s,
    reference: body.reference,
    label: `Lab 3 (${letter}): ${body.output_feedback_only ? "K = 0" : `γ = ${body.gamma}`}`,
    controller,
  };
}

for (const letter of LETTERS) {
  panels[letter] = new MotorPanel($(`motor-${letter}`), {
    name: `lab3-fig11${letter}`,
    title: `Fig. 11(${letter}): measured and predicted`,
    // (b) runs the γ typed in its field even when Run is clicked before that γ's design is back.
    body: letter === "b" ? () => designB().then(() => runBody("b")) : () => runBody(letter),
    stationName: stationNamer($("station")),
    label: () => {
      const b = plans[letter]?.body;
      return b ? (b.output_feedback_only ? "K = 0" : `γ = ${b.gamma}`) : "";
    },
  });
}

$("exp-b-gamma").addEventListener("change", () => {
  if (!last) return;
  designB()
    .then(() => gamma.update(last.body, last.design))
    .catch(() => {}); // a refusal is shown beside the field
});

$("run-all").addEventListener("click", () => {
  for (const letter of LETTERS) panels[letter].run();
});

const twin = twinChoice($("station"));
const gamma = new GammaExperiment({
  station: $("station"),
  twin,
  gammaB: () => numberOf($("exp-b-gamma")),
  stationName: stationNamer($("station")),
});
keepStationsFresh($("station"), 5000, (found) => twin.update(found));
picker.ready.then(compute);
