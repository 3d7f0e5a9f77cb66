// A 422's per-field problems shown next to their inputs (inputs carry data-field="a.b" and an
// element id="a.b-error"); anything without a field goes in the form's alert box.

import { ApiError } from "./api.js";

export function clearErrors(form, box) {
  box.hidden = true;
  for (const el of form.querySelectorAll(".field-error")) {
    el.hidden = true;
    el.textContent = "";
  }
  for (const el of form.querySelectorAll("[aria-invalid]")) el.removeAttribute("aria-invalid");
}

/** The input for an error location: exact, or ignoring a tagged union's tag ("reference.pulse.x"). */
function inputFor(form, field) {
  const parts = field.split(".");
  const inputs = [...form.querySelectorAll("[data-field]")];
  const exact = inputs.find((input) => input.dataset.field === field);
  if (exact) return exact;
  for (const input of inputs) {
    const own = input.dataset.field.split(".");
    if (own[0] === parts[0] && own.at(-1) === parts.at(-1) && own.length > 1) return input;
  }
  return null;
}

export function showError(form, box, err) {
  const loose = [];
  if (err instanceof ApiError && err.fields.length) {
    for (const { field, msg } of err.fields) {
      const input = field ? inputFor(form, field) : null;
      const slot = input ? document.getElementById(`${input.dataset.field}-error`) : null;
      if (slot) {
        slot.textContent = slot.textContent ? `${slot.textContent}; ${msg}` : msg;
        slot.hidden = false;
        input.setAttribute("aria-invalid", "true");
      } else {
        loose.push(field ? `${field}: ${msg}` : msg);
      }
    }
    box.textContent = loose.length ? loose.join("; ") : "Please correct the marked fields.";
  } else {
    box.textContent = err instanceof Error ? err.message : String(err);
  }
  box.hidden = false;
}
