// The editor of one worksheet question, by kind: its prompt, points and help, and per kind the
// expected number (unit, tolerance), the choices (and the correct one), the model answer, or how
// many runs may be attached. Inputs carry data-field="sections.S.questions.Q.name" (the API's 422
// locations, the union's tag left out) and write straight into the question object.

import { el } from "./worksheet-fields.js";

export const KIND_LABELS = {
  text: "Free text",
  number: "Number (unit, tolerance)",
  choice: "Multiple choice",
  run: "Attach runs",
  plot: "Attach a plot",
  model: "Attach a model",
};

/** A new question of `kind` whose key is not in `taken`. */
export function newQuestion(kind, taken) {
  let n = 1;
  while (taken.has(`${kind}_${n}`)) n += 1;
  const q = { kind, key: `${kind}_${n}`, prompt: "", points: 1, help: "" };
  if (kind === "text") Object.assign(q, { model_answer: "" });
  if (kind === "number") Object.assign(q, { unit: "", expected: null, tolerance: 0, relative: false });
  if (kind === "choice") {
    Object.assign(q, { options: [{ key: "a", label: "Option A" }, { key: "b", label: "Option B" }], expected: null });
  }
  if (kind === "run") Object.assign(q, { max_items: 3 });
  return q;
}

/** The value of a number input: null when empty (if `nullable`), else the raw text when it is not
 * a number, so that the API names the problem. */
function numberOf(input, nullable) {
  const raw = input.value.trim();
  if (raw === "") return nullable ? null : raw;
  const n = Number(raw);
  return Number.isFinite(n) ? n : raw;
}

/** A labelled input with its error slot. */
export function field(label, path, input, className = "field") {
  input.id = `f-${path}`;
  input.dataset.field = path;
  return el("div", { className }, el("label", { for: input.id, text: label }), input,
    el("p", { className: "field-error", id: `${path}-error`, hidden: true }));
}

function textInput(obj, name, onEdit, { multiline = false, rows = 2 } = {}) {
  const input = multiline ? el("textarea", { rows }) : el("input", { type: "text" });
  input.value = obj[name] ?? "";
  input.addEventListener("input", () => {
    obj[name] = input.value;
    onEdit();
  });
  return input;
}

function numberInput(obj, name, onEdit, { nullable = false, min, step = "any" } = {}) {
  const input = el("input", { type: "number", step, min, className: "tpl-number" });
  input.value = obj[name] ?? "";
  input.addEventListener("input", () => {
    obj[name] = numberOf(input, nullable);
    onEdit();
  });
  return input;
}

function checkbox(obj, name, label, path, onEdit) {
  const box = el("input", { type: "checkbox", id: `f-${path}` });
  box.dataset.field = path;
  box.checked = Boolean(obj[name]);
  box.addEventListener("change", () => {
    obj[name] = box.checked;
    onEdit();
  });
  return el("label", { className: "choice", for: box.id }, box, label);
}

function numberFields(q, path, onEdit) {
  return [
    el("div", { className: "field-row" },
      field("Expected value", `${path}.expected`, numberInput(q, "expected", onEdit, { nullable: true })),
      field("Tolerance", `${path}.tolerance`, numberInput(q, "tolerance", onEdit, { min: 0 })),
      field("Unit", `${path}.unit`, textInput(q, "unit", onEdit))),
    checkbox(q, "relative", "The tolerance is relative (0.15 = ±15 %)", `${path}.relative`, onEdit),
    q.truth ? el("p", { className: "hint", text: q.truth.startsWith("model.") ? `Checked against the team's saved model (${q.truth}) when it has one.` : `Checked against the station's calibrated ${q.truth} when known.` }) : null,
  ];
}

function choiceFields(q, path, onEdit) {
  const expected = el("select", {});
  const refresh = () => {
    const keep = q.expected;
    expected.replaceChildren(el("option", { value: "", text: "(none: graded by hand)" }),
      ...q.options.map((o) => el("option", { value: o.key, text: `${o.key}: ${o.label}` })));
    expected.value = q.options.some((o) => o.key === keep) ? keep : "";
  };
  expected.addEventListener("change", () => {
    q.expected = expected.value || null;
    onEdit();
  });
  const list = el("div", { className: "tpl-options" });
  const draw = () => {
    list.replaceChildren(...q.options.map((o, i) => {
      const key = textInput(o, "key", () => { refresh(); onEdit(); });
      const label = textInput(o, "label", () => { refresh(); onEdit(); });
      const remove = el("button", { type: "button", text: "Remove", "aria-label": `Remove option ${i + 1}` });
      remove.addEventListener("click", () => {
        q.options.splice(i, 1);
        draw();
        onEdit();
      });
      return el("div", { className: "field-row tpl-option" },
        field(`Option ${i + 1} key`, `${path}.options.${i}.key`, key, "field tpl-key"),
        field(`Option ${i + 1} label`, `${path}.options.${i}.label`, label, "field tpl-wide"), remove);
    }));
    refresh();
  };
  const add = el("button", { type: "button", text: "Add option" });
  add.addEventListener("click", () => {
    const keys = new Set(q.options.map((o) => o.key));
    let n = q.options.length;
    while (keys.has(String.fromCharCode(97 + (n % 26)) + (n >= 26 ? n : ""))) n += 1;
    q.options.push({ key: String.fromCharCode(97 + (n % 26)) + (n >= 26 ? n : ""), label: "" });
    draw();
    onEdit();
  });
  draw();
  return [list, add, field("Correct option", `${path}.expected`, expected)];
}

function kindFields(q, path, onEdit) {
  if (q.kind === "number") return numberFields(q, path, onEdit);
  if (q.kind === "choice") return choiceFields(q, path, onEdit);
  if (q.kind === "text") {
    return [field("Model answer (shown to graders)", `${path}.model_answer`, textInput(q, "model_answer", onEdit, { multiline: true }))];
  }
  if (q.kind === "run") return [field("At most this many runs", `${path}.max_items`, numberInput(q, "max_items", onEdit, { min: 1, step: 1 }))];
  return [el("p", { className: "hint", text: q.kind === "plot" ? "The team picks one of its runs; its plot is drawn from the stored data." : "The team picks one of its saved models." })];
}

/**
 * The editor of question `q` at `path`; `actions` = {up, down, remove} (null: not offered).
 * @returns {HTMLElement}
 */
export function questionEditor(q, path, onEdit, actions) {
  const tools = el("div", { className: "row-actions" });
  for (const [name, label] of [["up", "Up"], ["down", "Down"], ["remove", "Remove"]]) {
    const b = el("button", { type: "button", text: label, "aria-label": `${label}: ${q.key}`, disabled: !actions[name] });
    if (actions[name]) b.addEventListener("click", actions[name]);
    tools.append(b);
  }
  return el("fieldset", { className: "tpl-question", "data-key": q.key, "data-kind": q.kind },
    el("legend", { text: KIND_LABELS[q.kind] || q.kind }),
    el("div", { className: "field-row" },
      field("Key", `${path}.key`, textInput(q, "key", onEdit), "field tpl-key"),
      field("Points", `${path}.points`, numberInput(q, "points", onEdit, { min: 0 }), "field tpl-key"),
      tools),
    field("Prompt", `${path}.prompt`, textInput(q, "prompt", onEdit, { multiline: true })),
    field("Help (optional)", `${path}.help`, textInput(q, "help", onEdit)),
    ...kindFields(q, path, onEdit));
}
