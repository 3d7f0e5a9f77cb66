// Lab 3's γ experiment: the design computed for a model the student mistunes on purpose (its k
// times a factor), with γ = the design's (10) and experiment (b)'s (0.84), each predicted on the
// motor (POST /api/v1/simulations: the mistuned controller on the true plant) and run there.
// On an exact model γ changes nothing in the response to r (separation); with the model wrong,
// the motor is 1/factor times stronger than the design assumes, the loop gain grows by 1/factor
// and only the gain margin divided by that is left: the slow estimator (GM 2.30 against 2.97)
// shows it first.

import { api } from "./api.js";
import { markStale, numberOf } from "./design-form.js";
import { num, vector } from "./format.js";
import { MotorPanel } from "./motor-panel.js";
import { chosenStation } from "./stations.js";

const SS = "/api/v1/designs/state-space";
const SIM = "/api/v1/simulations";
const $ = (id) => document.getElementById(id);

/** The largest y while the first pulse is on, as overshoot [%] of its amplitude (a student's
 * reading of the plot); null when there is no pulse. */
export function pulseOvershoot(prediction, reference) {
  const amplitude = reference?.amplitude;
  if (!amplitude || !prediction) return null;
  let peak = -Infinity;
  prediction.t_s.forEach((t, i) => {
    if (t < reference.width_s) peak = Math.max(peak, prediction.y_deg[i]);
  });
  return Number.isFinite(peak) ? (100 * (peak - amplitude)) / amplitude : null;
}

export class GammaExperiment {
  /**
   * @param {{station: HTMLSelectElement, twin: {checked: () => boolean},
   *          gammaB: () => number | null, stationName: (id: number) => string}} options
   */
  constructor({ station, twin, gammaB, stationName }) {
    this.station = station;
    this.twin = twin;
    this.cases = [
      { id: "m1", gamma: (body) => body.gamma },
      { id: "m2", gamma: () => gammaB() },
    ];
    this.plans = {};
    this.panels = {};
    this.last = null;
    for (const c of this.cases) {
      this.panels[c.id] = new MotorPanel($(`motor-${c.id}`), {
        name: `lab3-gamma-${c.id}`,
        title: `γ on a mistuned model (${c.id === "m1" ? "fast" : "slow"} estimator)`,
        body: () => this.runBody(c.id),
        stationName,
        label: () => (this.plans[c.id] ? `γ = ${this.plans[c.id].body.gamma}` : ""),
      });
    }
    $("run-gamma").addEventListener("click", () => {
      for (const c of this.cases) this.panels[c.id].run();
    });
    $("mistune").addEventListener("change", () => {
      if (this.last) this.update(this.last.body, this.last.design).catch(() => {});
    });
  }

  sections() {
    return this.cases.map((c) => $(`exp-${c.id}`));
  }

  /** The factor typed, or null with the reason shown beside the field. */
  factor() {
    const value = numberOf($("mistune"));
    const error = $("mistune-error");
    const ok = value != null && Number.isFinite(value) && value > 0 && value <= 100;
    error.hidden = ok;
    error.textContent = ok ? "" : "must be more than 0 (and at most 100)";
    $("mistune").setAttribute("aria-invalid", String(!ok));
    return ok ? value : null;
  }

  /** Design and predict both cases for the main design `design` (request `body`). */
  async update(body, design) {
    this.last = { body, design };
    const factor = this.factor();
    if (design.ts_ms == null) {
      $("gamma-hint").textContent = "A continuous design cannot run on a motor: choose a sample period.";
      return;
    }
    if (factor == null) {
      markStale(this.sections(), "Out of date: the factor typed was refused.");
      return;
    }
    const p = design.plant;
    const model = { k: p.k * factor, zeta: p.zeta, wn_rad_s: p.wn_rad_s, deadzone: p.deadzone };
    $("gamma-hint").textContent =
      `Both are designed for k = ${num(model.k, 4)} (${num(p.k, 4)} × ${num(factor)}) and run on the ` +
      `motor, whose k is ${num(1 / factor, 3)} times larger: the loop gain grows by ${num(1 / factor, 3)}.`;
    const found = await Promise.all(this.cases.map((c) => this.plan(c, body, model, factor)));
    const left = found.map((f) => f.left);
    const [fast, slow] = this.cases.map((c) => this.plans[c.id].body.gamma);
    $("gamma-compare").textContent =
      `Gain margin left on the motor: γ = ${num(fast)}: ${num(left[0], 3)}, γ = ${num(slow)}: ` +
      `${num(left[1], 3)}. ` +
      (left[1] < left[0]
        ? "The slower estimator has less: expect more overshoot and ringing with it."
        : "The faster estimator has less here.");
  }

  async plan(c, body, model, factor) {
    const designBody = { ...body, plant: model, gamma: c.gamma(body), output_feedback_only: false };
    const design = await api(SS, { method: "POST", json: designBody });
    const run = this.runFor(designBody, design);
    const sim = await api(SIM, {
      method: "POST",
      json: { ...run, simulate: undefined, plant: body.plant, model: "faithful" },
    });
    this.plans[c.id] = { body: designBody, design, run };
    const section = $(`exp-${c.id}`);
    markStale([section], null);
    section.querySelector('[data-role="gamma"]').textContent = num(designBody.gamma);
    const gm = design.gain_margin;
    const left = gm == null ? null : gm * factor;
    const overshoot = pulseOvershoot(sim, body.reference);
    section.dataset.gainMargin = String(gm);
    section.dataset.marginLeft = String(left);
    section.dataset.predictedOvershoot = String(overshoot);
    section.querySelector('[data-role="summary"]').textContent =
      `K = ${vector(design.K, 4)}, kp = ${num(design.kp, 5)}; gain margin of the design (on its ` +
      `model) ${num(gm, 4)}; on the motor about ${num(gm, 4)} × ${num(factor)} = ${num(left, 3)}` +
      (left != null && left < 1 ? " (below 1: the loop oscillates, saturated)" : "") +
      `; predicted overshoot on the motor ${num(overshoot, 3)} %.`;
    this.panels[c.id].setPrediction(sim, `predicted y on the motor [°]`);
    return { left };
  }

  runFor(designBody, design) {
    return {
      station_id: chosenStation(this.station),
      simulate: this.twin.checked(),
      ts_ms: design.ts_ms,
      duration_s: designBody.duration_s,
      reference: designBody.reference,
      label: `Lab 3 (γ test): γ = ${designBody.gamma}, k × ${num(designBody.plant.k / this.last.design.plant.k)}`,
      controller: {
        kind: "state_space",
        zeta_cl: designBody.zeta_cl,
        wn_cl_rad_s: designBody.wn_cl_rad_s,
        p: designBody.p,
        gamma: designBody.gamma,
        estimator: designBody.estimator,
        output_feedback_only: false,
        plant: designBody.plant,
      },
    };
  }

  runBody(id) {
    const plan = this.plans[id];
    if (!plan) throw new Error("Compute a discrete design first.");
    return { ...plan.run, station_id: chosenStation(this.station), simulate: this.twin.checked() };
  }
}
