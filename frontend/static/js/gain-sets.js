// Lab 2's list of extra gain sets predicted alongside the design (Fig. 5): a table of kp, ki,
// kd rows that the student edits, adds to, removes, or fills from the paper's presets.

import { numberOf } from "./design-form.js";

export const PRESETS = {
  fig5a: { main: { kp: 0.5, ki: 0, kd: 0 }, others: [{ kp: 0.1, ki: 0, kd: 0 }, { kp: 10, ki: 0, kd: 0 }] },
  fig5b: { main: { kp: 0.5, ki: 0, kd: 0 }, others: [{ kp: 0.5, ki: 5, kd: 0 }, { kp: 0.5, ki: 10, kd: 0 }] },
};
const GAINS = ["kp", "ki", "kd"];
const MAX_ROWS = 10;

export class GainSets {
  /** @param {HTMLTableSectionElement} body the table's tbody  @param {HTMLButtonElement} add */
  constructor(body, add) {
    this.body = body;
    this.add = add;
    add.addEventListener("click", () => {
      this.append({ kp: 1, ki: 0, kd: 0 });
      this.body.querySelector("tr:last-child input").focus();
    });
  }

  /** Replace the rows with `sets` ([{kp, ki, kd}]). */
  set(sets) {
    this.body.replaceChildren();
    for (const gains of sets) this.append(gains);
  }

  append(gains) {
    const tr = document.createElement("tr");
    for (const name of GAINS) {
      const td = document.createElement("td");
      const input = document.createElement("input");
      input.type = "number";
      input.step = "any";
      input.value = String(gains[name] ?? 0);
      input.dataset.gain = name;
      td.append(input);
      const error = document.createElement("p");
      error.className = "field-error";
      error.hidden = true;
      td.append(error);
      tr.append(td);
    }
    const td = document.createElement("td");
    const remove = document.createElement("button");
    remove.type = "button";
    remove.className = "link-button";
    remove.textContent = "Remove";
    remove.addEventListener("click", () => {
      const next = tr.nextElementSibling || tr.previousElementSibling;
      tr.remove();
      this.renumber();
      // Keyboard users keep their place: the next row's Remove, else "Add a gain set".
      (next ? next.querySelector("button") : this.add).focus();
    });
    td.append(remove);
    tr.append(td);
    this.body.append(tr);
    this.renumber();
  }

  /** Field names compare.i.kp (so a 422 lands on its input) and labels per row. */
  renumber() {
    [...this.body.rows].forEach((tr, i) => {
      for (const input of tr.querySelectorAll("input")) {
        const field = `compare.${i}.${input.dataset.gain}`;
        input.dataset.field = field;
        input.setAttribute("aria-label", `${input.dataset.gain} of gain set ${i + 1}`);
        input.setAttribute("aria-describedby", `${field}-error`);
        input.nextElementSibling.id = `${field}-error`;
      }
      tr.querySelector("button").setAttribute("aria-label", `Remove gain set ${i + 1}`);
    });
    this.add.disabled = this.body.rows.length >= MAX_ROWS;
  }

  /** The rows as the API's `compare` list. */
  values() {
    return [...this.body.rows].map((tr) => {
      const gains = {};
      for (const input of tr.querySelectorAll("input")) gains[input.dataset.gain] = numberOf(input) ?? 0;
      return gains;
    });
  }
}
