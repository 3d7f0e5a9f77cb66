// A 422's per-field problems shown next to their inputs (inputs carry data-field="a.b" and an
// error slot: the .field-error their aria-describedby names, else id="a.b-error"); anything
// without a field goes in the form's alert box. With `plain`, the validator's wording ("Input
// should be greater than 0") becomes words a student reads at a glance ("must be more than 0").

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

/** The error slot of `input`: the .field-error its aria-describedby names, else "<field>-error". */
function slotFor(input) {
  for (const id of (input.getAttribute("aria-describedby") || "").split(/\s+/)) {
    const el = id ? document.getElementById(id) : null;
    if (el && el.classList.contains("field-error")) return el;
  }
  return document.getElementById(`${input.dataset.field}-error`);
}

/** A limit of the validator's `ctx` ("1000.0" → "1000"). */
function bound(ctx, key) {
  const value = Number(ctx?.[key]);
  return Number.isFinite(value) ? String(value) : String(ctx?.[key] ?? "?");
}

/** Pydantic's error types in words (the server's own sentences are kept as they are). */
const WORDS = {
  missing: () => "enter a value",
  float_type: () => "enter a number",
  float_parsing: () => "enter a number",
  int_type: () => "enter a whole number",
  int_parsing: () => "enter a whole number",
  int_from_float: () => "enter a whole number (no decimals)",
  finite_number: () => "enter an ordinary number (not infinite)",
  greater_than: (ctx) => `must be more than ${bound(ctx, "gt")}`,
  greater_than_equal: (ctx) => `must be ${bound(ctx, "ge")} or more`,
  less_than: (ctx) => `must be less than ${bound(ctx, "lt")}`,
  less_than_equal: (ctx) => `must be ${bound(ctx, "le")} or less`,
  too_long: (ctx) => `at most ${ctx?.max_length ?? "a few"} entries`,
  literal_error: () => "choose one of the offered values",
};

/** One problem `{msg, type, ctx}` of a 422 in words. */
export function plainProblem({ msg, type, ctx }) {
  const words = WORDS[type];
  return words ? words(ctx) : msg;
}

/** The label a person reads for `field` on this page ("Ts [ms]"), else the field's name. */
function labelOf(form, field) {
  const last = (el) => el.dataset.field.split(".").at(-1) === field.split(".").at(-1);
  const input = field ? inputFor(form, field) || [...form.querySelectorAll("[data-field]")].find(last) : null;
  const label = input ? input.labels?.[0]?.textContent || input.getAttribute("aria-label") : null;
  return (label || field).trim();
}

/** `msg` with the API's field names in it ("must not exceed period_s") read as their labels. */
function withLabels(form, msg) {
  return msg.replace(/\b[a-z]+(?:_[a-z]+)+\b/g, (name) => {
    const label = labelOf(form, name);
    return label === name ? name : `“${label}”`;
  });
}

/** The problems of a 422 as `{field, msg}`, plain when asked (the raw ones otherwise). */
function problems(err, plain, form) {
  const raw = Array.isArray(err.body?.detail) ? err.body.detail : null;
  if (!plain || !raw || raw.length !== err.fields.length) return err.fields;
  return err.fields.map(({ field }, i) => ({ field, msg: withLabels(form, plainProblem(raw[i])) }));
}

/** `err` as one sentence for a message box: "Ts [ms]: must be 1 or more". */
export function plainMessage(err, form = document) {
  if (!(err instanceof ApiError) || !err.fields.length) return err instanceof Error ? err.message : String(err);
  return problems(err, true, form)
    .map(({ field, msg }) => (field ? `${labelOf(form, field)}: ${msg}` : msg))
    .join("; ");
}

export function showError(form, box, err, { plain = false } = {}) {
  const loose = [];
  if (err instanceof ApiError && err.fields.length) {
    for (const { field, msg } of problems(err, plain, form)) {
      const input = field ? inputFor(form, field) : null;
      const slot = input ? slotFor(input) : null;
      if (slot) {
        slot.textContent = slot.textContent ? `${slot.textContent}; ${msg}` : msg;
        slot.hidden = false;
        input.setAttribute("aria-invalid", "true");
      } else {
        loose.push(field ? `${plain ? labelOf(form, field) : field}: ${msg}` : msg);
      }
    }
    box.textContent = loose.length ? loose.join("; ") : "Please correct the marked fields.";
  } else {
    box.textContent = err instanceof Error ? err.message : String(err);
  }
  box.hidden = false;
}
