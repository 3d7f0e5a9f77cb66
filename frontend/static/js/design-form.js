// Shared parts of the design forms (Labs 2 and 3): numbers from inputs, the sample period
// (or continuous time), and the plant picker (team's model, the paper's, or typed in).

import { PLANT_SOURCE, plantText } from "./format.js";
import { describeTeamModel, fetchTeamModel } from "./team-model.js";

export const PAPER_PLANT = { k: 8.34, zeta: 1, wn_rad_s: 40, deadzone: 0 };

/** The input's number, null when empty (the server then names the field if it is required). */
export function numberOf(input) {
  const raw = input.value.trim();
  return raw === "" ? null : Number(raw);
}

/** Ts in whole ms from `tsInput`, or null when `continuousBox` is ticked. */
export function sampleTime(tsInput, continuousBox) {
  return continuousBox.checked ? null : numberOf(tsInput);
}

/** Disable the Ts input while "continuous" is ticked. */
export function linkContinuous(tsInput, continuousBox) {
  const sync = () => {
    tsInput.disabled = continuousBox.checked;
  };
  continuousBox.addEventListener("change", sync);
  sync();
}

export class PlantPicker {
  /** @param {HTMLFieldSetElement} root the plant_picker macro's fieldset */
  constructor(root) {
    this.root = root;
    this.custom = root.querySelector("#plant-custom");
    for (const radio of root.querySelectorAll('input[name="plant-source"]')) {
      radio.addEventListener("change", () => this.sync());
    }
    this.sync();
    this.ready = this.load();
  }

  async load() {
    const text = this.root.querySelector("#team-model-text");
    try {
      this.team = await fetchTeamModel();
      text.textContent = `(${describeTeamModel(this.team)})`;
    } catch (err) {
      text.textContent = `(cannot read it: ${err.message})`;
    }
  }

  source() {
    const chosen = this.root.querySelector('input[name="plant-source"]:checked');
    return chosen ? chosen.value : "team";
  }

  sync() {
    const custom = this.source() === "custom";
    for (const input of this.custom.querySelectorAll("input")) input.disabled = !custom;
  }

  /** The `plant` of a request: null for the team's (the server falls back to the paper's). */
  plant() {
    const source = this.source();
    if (source === "paper") return { ...PAPER_PLANT };
    if (source !== "custom") return null;
    const get = (id) => numberOf(this.root.querySelector(`#${id}`));
    return {
      k: get("plant-k"),
      zeta: get("plant-zeta"),
      wn_rad_s: get("plant-wn"),
      deadzone: get("plant-deadzone") ?? 0,
    };
  }
}

/** "Plant: k = …, ζ = …, ωn = … (the paper's model)" for a response's `plant`, given the
 * picker's choice at request time (the paper's is sent as a plant, so the server says "request"). */
export function plantUsed(plant, chosen) {
  const source = plant.source === "request" && chosen === "paper" ? "paper" : plant.source;
  return `Plant: ${plantText(plant)} (${PLANT_SOURCE[source]}).`;
}

/**
 * Mark result `cards` out of date with `note` (an input was refused: CSS dims their
 * `[data-results]` parts and each card's `.stale-note` says why), or fresh when `note` is null.
 */
export function markStale(cards, note) {
  for (const card of cards) {
    card.dataset.stale = String(note != null);
    const el = card.querySelector(":scope > .stale-note");
    if (el) {
      el.hidden = note == null;
      el.textContent = note ?? "";
    }
  }
}

/** The name of station `id` as the picker `select` lists it ("S03"). */
export function stationNamer(select) {
  return (id) => {
    const option = [...select.options].find((o) => o.value === String(id));
    return option?.dataset.name || `station #${id}`;
  };
}
