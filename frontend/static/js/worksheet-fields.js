// One input per worksheet question, by kind: text, number (with unit), choice (radios), run
// (checkboxes of the team's runs), plot (a run and which plot, previewed), model (a select).
// Each field offers get() / set(value) / disable(); edits are reported through onEdit(value).

import { evidencePlot } from "./evidence-plot.js";

export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === "text") node.textContent = v;
    else if (k === "className") node.className = v;
    else node.setAttribute(k, v === true ? "" : String(v));
  }
  node.append(...children.filter((c) => c !== null && c !== undefined));
  return node;
}

const when = (iso) => new Date(iso).toLocaleString([], { dateStyle: "short", timeStyle: "short" });

/** "Team 1" for a team named "Team 1" or "1" (never "Team Team 1"). */
export function teamTitle(name) {
  return /^team\b/i.test(name) ? name : `Team ${name}`;
}

/** A run in words: its input and controller with their parameters, station, time, label. */
export function runLabel(r) {
  const what = r.summary || `${r.reference} · ${r.controller}`;
  const parts = [what, r.station, when(r.created_at), r.label ? `“${r.label}”` : null, `run #${r.id}`];
  return parts.filter(Boolean).join(" · ");
}

/** Whether run `r` fits evidence question `q` (its inputs and controllers; none named: any). */
export function fits(q, r) {
  const refs = q.reference_kinds || [];
  const ctrls = q.controller_kinds || [];
  return (!refs.length || refs.includes(r.reference)) && (!ctrls.length || ctrls.includes(r.controller));
}

export function modelLabel(m) {
  return `#${m.id} · k = ${m.k.toFixed(3)}, ζ = ${m.zeta.toFixed(2)}, ωn = ${m.wn_rad_s.toFixed(1)} rad/s (${m.source})`;
}

/** A value as text, for conflicts and read-only views. */
export function describe(q, value) {
  if (value === null || value === undefined || value === "") return "(empty)";
  if (q.kind === "choice") return (q.options.find((o) => o.key === value) || { label: value }).label;
  if (q.kind === "number") return `${value}${q.unit ? ` ${q.unit}` : ""}`;
  if (q.kind === "run") return value.map((id) => `run #${id}`).join(", ");
  if (q.kind === "plot") return `run #${value.run_id} (${value.plot})`;
  if (q.kind === "model") return `model #${value}`;
  return String(value);
}

function textField(q, id, onEdit) {
  const input = el("textarea", { id, rows: 4, maxlength: q.max_length || 4000, "data-field": `answers.${q.key}` });
  input.addEventListener("input", () => onEdit(input.value === "" ? null : input.value));
  return { node: input, get: () => input.value || null, set: (v) => (input.value = v ?? ""), inputs: [input] };
}

function numberField(q, id, onEdit) {
  const input = el("input", { id, type: "number", step: "any", inputmode: "decimal", "data-field": `answers.${q.key}` });
  const read = () => (input.value === "" || Number.isNaN(input.valueAsNumber) ? null : input.valueAsNumber);
  input.addEventListener("input", () => onEdit(read()));
  const node = el("div", { className: "number-with-unit" }, input, q.unit ? el("span", { text: q.unit }) : null);
  return { node, get: read, set: (v) => (input.value = v ?? ""), inputs: [input] };
}

function choiceField(q, id, onEdit) {
  const radios = q.options.map((o) =>
    el("input", { type: "radio", name: id, value: o.key, id: `${id}-${o.key}` }),
  );
  const node = el("div", { className: "choices", role: "radiogroup", "aria-labelledby": `${id}-label` },
    ...radios.map((r, i) => el("label", { className: "choice", for: r.id }, r, q.options[i].label)));
  const get = () => (radios.find((r) => r.checked) || { value: null }).value;
  for (const r of radios) r.addEventListener("change", () => onEdit(get()));
  return { node, get, set: (v) => radios.forEach((r) => (r.checked = r.value === v)), inputs: radios };
}

// The runs a picker offers: those that fit the question, and any already chosen; all of them
// once the student asks ("show every run").
function offered(q, runs, chosen, all) {
  return all ? runs : runs.filter((r) => fits(q, r) || chosen.has(r.id));
}

function allToggle(q, ctx, redraw) {
  const button = el("button", { type: "button", className: "link-button", "data-show-all": "" });
  const state = { all: false };
  const label = () => {
    const total = ctx.evidence.runs.length;
    const fitting = ctx.evidence.runs.filter((r) => fits(q, r)).length;
    button.hidden = fitting === total;
    button.textContent = state.all ? `Show only the runs that fit (${fitting})` : `Show every run (${total})`;
  };
  button.addEventListener("click", () => {
    state.all = !state.all;
    redraw();
  });
  return { button, state, label };
}

function runField(q, id, onEdit, ctx) {
  const list = el("div", { className: "pickers", id, "data-picker": "run" });
  let boxes = [];
  const get = () => {
    const ids = boxes.filter((b) => b.checked).map((b) => Number(b.value));
    return ids.length ? ids : null;
  };
  const toggle = allToggle(q, ctx, () => fill(ctx.evidence.runs, get()));
  const fill = (runs, value) => {
    const chosen = new Set(value || []);
    const shown = offered(q, runs, chosen, toggle.state.all);
    boxes = shown.map((r) => el("input", { type: "checkbox", value: r.id, id: `${id}-${r.id}` }));
    boxes.forEach((b) => {
      b.checked = chosen.has(Number(b.value));
      b.addEventListener("change", () => onEdit(get()));
    });
    const none = runs.length ? "None of your runs fits this question yet." : "No runs yet: run the experiment on the lab page, then refresh.";
    list.replaceChildren(...(shown.length ? boxes.map((b, i) => el("label", { className: "choice", for: b.id }, b, runLabel(shown[i])))
      : [el("p", { className: "hint", text: none })]));
    toggle.label();
  };
  fill(ctx.evidence.runs, null);
  const node = el("div", { className: "run-picker" }, list, toggle.button);
  return { node, get, set: (v) => fill(ctx.evidence.runs, v), refill: (v) => fill(ctx.evidence.runs, v), inputs: () => boxes };
}

function options(select, items, label, empty) {
  select.replaceChildren(el("option", { value: "", text: empty }), ...items.map((it) => el("option", { value: it.id, text: label(it) })));
}

function plotField(q, id, onEdit, ctx) {
  const run = el("select", { id, "data-field": `answers.${q.key}` });
  const which = el("select", { id: `${id}-plot`, "aria-label": "Which plot" },
    el("option", { value: "angle", text: "angle y and reference r" }), el("option", { value: "input", text: "motor power u" }));
  const preview = el("div", { className: "evidence-plot", id: `${id}-preview` });
  const get = () => (run.value ? { run_id: Number(run.value), plot: which.value } : null);
  const show = () => {
    const v = get();
    if (v) evidencePlot(preview, ctx.worksheetId, v.run_id, v.plot);
    else preview.replaceChildren();
  };
  const set = (v) => {
    const chosen = new Set(v ? [v.run_id] : []);
    options(run, offered(q, ctx.evidence.runs, chosen, toggle.state.all), runLabel, "Choose a run…");
    run.value = v ? String(v.run_id) : "";
    which.value = v ? v.plot : "angle";
    toggle.label();
    show();
  };
  const toggle = allToggle(q, ctx, () => set(get()));
  for (const s of [run, which]) s.addEventListener("change", () => { onEdit(get()); show(); });
  set(null);
  const node = el("div", { className: "plot-picker" }, el("div", { className: "field-row" }, run, which), toggle.button, preview);
  return { node, get, set, refill: set, inputs: [run, which] };
}

function modelField(q, id, onEdit, ctx) {
  const select = el("select", { id, "data-field": `answers.${q.key}` });
  const get = () => (select.value ? Number(select.value) : null);
  const set = (v) => {
    options(select, ctx.evidence.models, modelLabel, "Choose a saved model…");
    select.value = v ? String(v) : "";
  };
  select.addEventListener("change", () => onEdit(get()));
  set(null);
  return { node: select, get, set, refill: set, inputs: [select] };
}

const KINDS = { text: textField, number: numberField, choice: choiceField, run: runField, plot: plotField, model: modelField };

/** The field of question `q`; `ctx` = {worksheetId, evidence: {runs, models}}. */
export function makeField(q, onEdit, ctx) {
  const id = `q-${q.key}`;
  const field = KINDS[q.kind](q, id, onEdit, ctx);
  field.id = id;
  field.disable = (off) => {
    const inputs = typeof field.inputs === "function" ? field.inputs() : field.inputs;
    for (const input of inputs) input.disabled = off;
  };
  return field;
}
