// A 422's validation texts ("Input should be greater than or equal to 1") in words a student
// understands ("The sample period must be at least 1 ms."), before form-errors.js shows them
// beside their fields. Messages the server already words for people (the domain's refusals,
// the open-loop power range) are kept as they are.

import { ApiError } from "./api.js";

const NUMBER_EXPECTED = new Set(["float_type", "float_parsing", "missing", "finite_number"]);
const WHOLE_EXPECTED = new Set(["int_type", "int_parsing", "int_from_float"]);

function capitalised(words) {
  return words.charAt(0).toUpperCase() + words.slice(1);
}

/** "reference.pulse.amplitude" (a tagged union's location) → "reference.amplitude". */
function untagged(field) {
  const parts = field.split(".");
  return parts.length === 3 && parts[0] === "reference" ? `${parts[0]}.${parts[2]}` : field;
}

function bound(ctx, key, unit) {
  const value = ctx && ctx[key] != null ? String(ctx[key]) : "";
  return unit ? `${value} ${unit}` : value;
}

/** One problem of a 422 (`{type, loc, msg, ctx}`) in plain words, or null to keep its text. */
function plainWords(problem, label, unit) {
  const { type, ctx } = problem;
  if (NUMBER_EXPECTED.has(type)) return `Enter a number for ${label}.`;
  if (WHOLE_EXPECTED.has(type)) return `Enter a whole number for ${label}${unit ? ` (in ${unit})` : ""}.`;
  if (type === "greater_than") return `${capitalised(label)} must be more than ${bound(ctx, "gt", unit)}.`;
  if (type === "greater_than_equal") return `${capitalised(label)} must be at least ${bound(ctx, "ge", unit)}.`;
  if (type === "less_than") return `${capitalised(label)} must be less than ${bound(ctx, "lt", unit)}.`;
  if (type === "less_than_equal") return `${capitalised(label)} must be at most ${bound(ctx, "le", unit)}.`;
  return null;
}

/**
 * `err` with its per-field texts reworded for the fields named in `names`
 * (`{field: [label, unit]}`, e.g. `{ts_ms: ["the sample period", "ms"]}`); other errors as they are.
 */
export function plainRefusal(err, names) {
  const detail = err instanceof ApiError && err.body && Array.isArray(err.body.detail) ? err.body.detail : null;
  if (!detail || detail.length !== err.fields.length) return err;
  const fields = err.fields.map(({ field, msg }, i) => {
    const [label, unit] = names[field] || names[untagged(field)] || [];
    const words = label ? plainWords(detail[i], label, unit) : null;
    return { field, msg: words || (label ? capitalised(msg) : msg) };
  });
  const text = fields.map((f) => (f.field ? `${f.field}: ${f.msg}` : f.msg)).join("; ");
  return Object.assign(new ApiError(err.status, text, fields), { body: err.body });
}
