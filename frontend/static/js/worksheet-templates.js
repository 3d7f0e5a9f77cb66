// The course's three worksheet forms: pick one, edit its title, intro, time and feedback, its
// sections and their questions (add, remove, reorder), save it (a 422 is shown next to its field)
// or restore the paper's text. The course's instructors save; its assistants only read.

import { api } from "./api.js";
import { clearErrors, showError } from "./form-errors.js";
import { KIND_LABELS, field, newQuestion, questionEditor } from "./template-questions.js";
import { el } from "./worksheet-fields.js";

const $ = (id) => document.getElementById(id);
const courseId = Number($("templates").dataset.courseId);
const form = $("template-form");
const SECTION_NAMES = { instruction: "Instruction", observation: "Observation", conclusion: "Conclusion" };
const TAG = /(questions\.\d+)\.(?:text|number|choice|run|plot|model)(?=\.|$)/;
let templates = [];
let current = null; // the template being edited (a copy; the list keeps the saved one)
let dirty = false;
let canSave = false;

function say(id, text) {
  $(id).textContent = text;
  $(id).hidden = !text;
}

function edited() {
  dirty = true;
  say("save-status", "");
}

function move(list, i, by) {
  const [item] = list.splice(i, 1);
  list.splice(i + by, 0, item);
  edited();
  render();
}

function sectionEditor(section, si) {
  const path = `sections.${si}`;
  const title = el("input", { type: "text", maxlength: 200 });
  title.value = section.title;
  title.addEventListener("input", () => { section.title = title.value; edited(); });
  const text = el("textarea", { rows: 2 });
  text.value = section.text || "";
  text.addEventListener("input", () => { section.text = text.value; edited(); });
  const steps = el("textarea", { rows: Math.max(2, section.steps.length) });
  steps.value = section.steps.join("\n");
  steps.addEventListener("input", () => {
    section.steps = steps.value.split("\n").map((s) => s.trim()).filter(Boolean);
    edited();
  });
  const qs = section.questions;
  const questions = qs.map((q, qi) => questionEditor(q, `${path}.questions.${qi}`, edited, {
    up: qi > 0 ? () => move(qs, qi, -1) : null,
    down: qi < qs.length - 1 ? () => move(qs, qi, 1) : null,
    remove: () => { qs.splice(qi, 1); edited(); render(); },
  }));
  const kind = el("select", { id: `add-kind-${si}`, className: "narrow" },
    ...Object.entries(KIND_LABELS).map(([k, label]) => el("option", { value: k, text: label })));
  const add = el("button", { type: "button", id: `add-question-${si}`, text: "Add question" });
  add.addEventListener("click", () => {
    const taken = new Set(current.sections.flatMap((s) => s.questions.map((q) => q.key)));
    qs.push(newQuestion(kind.value, taken));
    edited();
    render();
    $(`f-${path}.questions.${qs.length - 1}.prompt`).focus();
  });
  return el("section", { className: "tpl-section", "data-section": section.kind },
    el("h3", { text: `${SECTION_NAMES[section.kind] || section.kind}` }),
    field("Section title", `${path}.title`, title),
    field("Text", `${path}.text`, text),
    section.kind === "instruction" ? field("Steps (one a line)", `${path}.steps`, steps) : null,
    ...questions,
    el("div", { className: "inline-form tpl-add" }, el("label", { for: kind.id, text: "New question" }), kind, add));
}

function render() {
  const t = current;
  $("editor-title").textContent = `Lab ${t.lab}: ${t.title}`;
  $("template-version").textContent = `version ${t.version}`;
  $("tpl-title").value = t.title;
  $("tpl-intro").value = t.intro;
  $("tpl-due").value = t.due_minutes;
  $("tpl-feedback").checked = t.immediate_feedback;
  $("tpl-sections").replaceChildren(...t.sections.map(sectionEditor));
  form.hidden = false;
  form.dataset.templateId = String(t.id);
  for (const a of $("template-list").querySelectorAll("a")) {
    if (Number(a.dataset.id) === t.id) a.setAttribute("aria-current", "page");
    else a.removeAttribute("aria-current");
  }
}

function drawList() {
  $("template-list").replaceChildren(...templates.map((t) => {
    const a = el("a", { href: `?lab=${t.lab}`, "data-id": t.id, "data-lab": t.lab, text: `Lab ${t.lab} · ${t.title}` });
    a.addEventListener("click", (event) => {
      event.preventDefault();
      if (dirty && !window.confirm("Discard the unsaved changes to this form?")) return;
      history.replaceState(null, "", `?lab=${t.lab}`);
      open(t);
    });
    return el("li", {}, a, el("span", { className: "hint", text: ` version ${t.version}` }));
  }));
}

function open(t) {
  current = structuredClone(t);
  dirty = false;
  clearErrors(form, $("save-error"));
  say("save-status", "");
  render();
}

function content() {
  const { title, intro, due_minutes, immediate_feedback, sections } = current;
  return { title, intro, due_minutes, immediate_feedback, sections };
}

/** The API's locations carry the question kind ("questions.2.number.tolerance"): drop it. */
function withoutTags(err) {
  for (const f of err.fields || []) f.field = f.field.replace(TAG, "$1");
  return err;
}

async function save(event) {
  event.preventDefault();
  clearErrors(form, $("save-error"));
  say("save-status", "");
  try {
    const saved = await api(`/api/v1/worksheet-templates/${current.id}`, { method: "PUT", json: content() });
    templates = templates.map((t) => (t.id === saved.id ? saved : t));
    drawList();
    open(saved);
    say("save-status", `Saved: version ${saved.version}. Worksheets opened from now on use it.`);
  } catch (err) {
    showError(form, $("save-error"), withoutTags(err));
  }
}

async function restore() {
  if (!window.confirm("Restore the paper's text of all three lab forms of this course? Your changes to them are lost (worksheets already opened keep theirs).")) return;
  clearErrors(form, $("save-error"));
  try {
    templates = await api(`/api/v1/courses/${courseId}/worksheet-templates/seed?reset=true`, { method: "POST" });
    drawList();
    open(templates.find((t) => t.lab === current.lab) || templates[0]);
    say("save-status", "The paper's text is restored.");
  } catch (err) {
    showError(form, $("save-error"), err);
  }
}

function bindTop() {
  $("tpl-title").addEventListener("input", () => { current.title = $("tpl-title").value; edited(); });
  $("tpl-intro").addEventListener("input", () => { current.intro = $("tpl-intro").value; edited(); });
  $("tpl-due").addEventListener("input", () => {
    const raw = $("tpl-due").value.trim();
    current.due_minutes = raw !== "" && Number.isFinite(Number(raw)) ? Number(raw) : raw;
    edited();
  });
  $("tpl-feedback").addEventListener("change", () => { current.immediate_feedback = $("tpl-feedback").checked; edited(); });
  form.addEventListener("submit", save);
  $("tpl-reset").addEventListener("click", restore);
  window.addEventListener("beforeunload", (event) => {
    if (dirty) event.preventDefault();
  });
}

async function start() {
  bindTop();
  try {
    const [course, list] = await Promise.all([
      api(`/api/v1/courses/${courseId}`),
      api(`/api/v1/courses/${courseId}/worksheet-templates`),
    ]);
    templates = list;
    canSave = course.my_role === "instructor";
    $("templates-title").textContent = `Worksheet forms · ${course.code}`;
  } catch (err) {
    say("templates-error", err.status === 404 ? "There is no such course, or you have no part in it." : err.message);
    return;
  }
  $("templates-readonly").hidden = canSave;
  $("tpl-save").disabled = !canSave;
  $("tpl-reset").disabled = !canSave;
  drawList();
  const lab = Number(new URLSearchParams(location.search).get("lab")) || 1;
  open(templates.find((t) => t.lab === lab) || templates[0]);
  $("templates").dataset.ready = "true";
}

start();
