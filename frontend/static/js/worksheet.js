// The student's worksheet page: the lab's form (instruction, observation, conclusion) with its
// questions, autosaved as they type (see autosave.js), evidence pickers listing the team's runs
// and models, the partner's changes merged in, conflicts shown side by side, and submission
// (after a confirmation listing the unanswered questions). Staff in no team pick a team's
// worksheet instead and see it read-only (worksheet-staff.js).

import { api } from "./api.js";
import { Autosave } from "./autosave.js";
import { describe, el, makeField, teamTitle } from "./worksheet-fields.js";
import { showTeamPicker, staffCourses } from "./worksheet-staff.js";

const $ = (id) => document.getElementById(id);
const form = $("worksheet");
const lab = Number(form.dataset.lab);
const fields = new Map(); // key → field
const questions = new Map(); // key → question
let ws = null;
let saver = null;
const ctx = { worksheetId: 0, evidence: { runs: [], models: [] } };

const STATE_TEXT = {
  saved: () => "All changes saved",
  saving: (n) => `Saving… (${n} unsaved)`,
  offline: (n) => `Offline — ${n} unsaved change${n === 1 ? "" : "s"}, kept on this computer`,
  error: (n) => `Not saved (${n}): retrying`,
  conflict: () => "Your partner changed an answer you edited: choose below",
  locked: () => "Locked: the worksheet was handed in",
  returned: () => "Graded and returned",
  readonly: () => "Read-only: only the team's members edit it",
  pick: () => "Choose a team",
  failed: () => "Could not open the worksheet",
};

function showState(name, n) {
  const badge = $("save-state");
  badge.dataset.state = name;
  badge.textContent = STATE_TEXT[name](n);
}

function showError(message) {
  $("ws-error").textContent = message;
  $("ws-error").hidden = !message;
}

function checkText(q, correct) {
  if (correct === true) return q.kind === "number" ? "✓ within the tolerance" : "✓ expected answer";
  return q.kind === "number" ? "✗ not within the tolerance" : "✗ not the expected answer";
}

function expectedText(q) {
  if (q.kind === "number" && q.expected != null) {
    const tol = q.relative ? `${Math.round(q.tolerance * 100)} %` : `${q.tolerance}`;
    return `Expected: ${q.expected} ${q.unit || ""} ± ${tol}`;
  }
  if (q.kind === "choice" && q.expected) return `Expected: ${describe(q, q.expected)}`;
  if (q.kind === "text" && q.model_answer) return `Model answer: ${q.model_answer}`;
  return "";
}

function questionBlock(q) {
  const field = makeField(q, (value) => saver && saver.edit(q.key, value), ctx);
  fields.set(q.key, field);
  questions.set(q.key, q);
  const label = el("label", { for: field.id, id: `${field.id}-label`, className: "prompt" }, q.prompt,
    el("span", { className: "points", text: ` (${q.points} pt)` }));
  return el("div", { className: "question", "data-key": q.key, "data-kind": q.kind },
    label,
    q.help ? el("p", { className: "hint", text: q.help }) : null,
    field.node,
    el("p", { className: "field-error", id: `answers.${q.key}-error`, hidden: true }),
    el("p", { className: "check", hidden: true }),
    el("div", { className: "conflict", role: "alert", hidden: true }),
    el("p", { className: "expected hint", hidden: true }),
    el("p", { className: "grade", hidden: true }));
}

function render() {
  $("ws-title").textContent = ws.title;
  $("ws-team").textContent = teamTitle(ws.team_name);
  const sections = ws.sections.map((s) =>
    el("section", { className: "card ws-section", "data-section": s.kind },
      el("h2", { text: s.title }),
      s.text ? el("p", { text: s.text }) : null,
      s.steps.length ? el("ol", { className: "steps" }, ...s.steps.map((t) => el("li", { text: t }))) : null,
      ...s.questions.map(questionBlock)));
  form.replaceChildren(...sections);
}

function part(key, name) {
  return form.querySelector(`.question[data-key="${key}"] .${name}`);
}

/** Show the server's answers, except where this page has edits of its own pending. */
function apply(next, { values }) {
  ws = next;
  const pending = saver ? saver.unsaved() : new Map();
  for (const [key, field] of fields) {
    const answer = ws.answers[key];
    const server = answer ? answer.value : null;
    if (values && !pending.has(key) && JSON.stringify(field.get()) !== JSON.stringify(server)) field.set(server);
    const check = part(key, "check");
    check.hidden = !answer || answer.correct == null;
    if (answer && answer.correct != null) {
      check.textContent = checkText(questions.get(key), answer.correct);
      check.dataset.correct = String(answer.correct);
    }
    const grade = answer && answer.grade;
    part(key, "grade").hidden = !grade || grade.points == null && !grade.comment;
    if (grade) part(key, "grade").textContent = `Grade: ${grade.points ?? "–"} / ${questions.get(key).points}${grade.comment ? ` — ${grade.comment}` : ""}`;
    const expected = expectedText(questions.get(key));
    part(key, "expected").hidden = ws.status !== "returned" || !expected;
    part(key, "expected").textContent = expected;
    field.disable(!ws.can_edit);
  }
  if (saver) saver.observe([...fields.keys()], ws.revision);
  showStatus();
}

function showStatus() {
  const status = $("ws-status");
  status.textContent = ws.status;
  status.className = `status status-${ws.status}`;
  $("ws-due").textContent = new Date(ws.due_at).toLocaleString([], { dateStyle: "medium", timeStyle: "short" });
  $("ws-due").setAttribute("datetime", ws.due_at);
  $("submit").disabled = !ws.can_edit;
  $("submit").hidden = !ws.can_edit;
  $("refresh-evidence").hidden = !ws.can_edit;
  $("ws-total").hidden = ws.total_points == null;
  $("ws-total").textContent = `Total: ${ws.total_points} / ${ws.max_points} points`;
  const late = new Date(ws.due_at) < new Date();
  $("submit-note").textContent = !ws.can_edit
    ? `Handed in ${ws.submitted_at ? new Date(ws.submitted_at).toLocaleString() : ""}.`
    : late ? "The deadline has passed: your answers are still saved; ask your instructor to reopen the worksheet."
      : "Submit before the end of the session; the worksheet is locked afterwards.";
}

function showConflicts(conflicts, revision) {
  for (const c of conflicts) {
    const q = questions.get(c.key);
    const box = part(c.key, "conflict");
    const mine = el("button", { type: "button", "data-choice": "mine", text: "Keep mine" });
    const theirs = el("button", { type: "button", "data-choice": "theirs", text: `Take ${c.theirs_by || "theirs"}'s` });
    box.replaceChildren(
      el("p", { text: `${c.theirs_by || "Your partner"} changed this answer while you were editing it.` }),
      el("div", { className: "versions" },
        el("div", {}, el("strong", { text: "Yours" }), el("p", { className: "yours", text: describe(q, c.yours) })),
        el("div", {}, el("strong", { text: `${c.theirs_by || "Theirs"}` }), el("p", { className: "theirs", text: describe(q, c.theirs) }))),
      el("div", { className: "actions" }, mine, theirs));
    box.hidden = false;
    const done = (keepMine) => {
      box.hidden = true;
      if (!keepMine) fields.get(c.key).set(c.theirs);
      saver.resolve(c.key, keepMine, revision);
    };
    mine.addEventListener("click", () => done(true));
    theirs.addEventListener("click", () => done(false));
  }
}

function showInvalid(err) {
  for (const slot of form.querySelectorAll(".field-error")) slot.hidden = true;
  for (const { field, msg } of err.fields) {
    const slot = document.getElementById(`${field}-error`);
    if (slot) {
      slot.textContent = msg;
      slot.hidden = false;
    } else showError(msg);
  }
}

async function refreshEvidence() {
  ctx.evidence = await api(`/api/v1/worksheets/${ws.id}/evidence`);
  for (const [key, field] of fields) {
    if (!field.refill || !saver) continue;
    const pending = saver.unsaved();
    field.refill(pending.has(key) ? pending.get(key) : ws.answers[key]?.value ?? null);
  }
  apply(ws, { values: false });
}

/** Ask before handing in, listing the questions still unanswered (each a link to its field). */
function confirmSubmit() {
  const dialog = $("submit-dialog");
  const open = [...fields].filter(([, field]) => field.get() == null);
  $("submit-dialog-text").textContent = open.length
    ? `${open.length} question${open.length === 1 ? " is" : "s are"} still unanswered:`
    : "Every question is answered.";
  $("unanswered").replaceChildren(...open.map(([key, field]) => {
    const link = el("a", { href: `#${field.id}`, text: questions.get(key).prompt });
    link.addEventListener("click", (event) => {
      event.preventDefault();
      dialog.close();
      const target = document.getElementById(field.id);
      target.scrollIntoView({ block: "center" });
      (target.matches("input, select, textarea") ? target : target.querySelector("input, select, textarea"))?.focus();
    });
    return el("li", {}, link);
  }));
  $("unanswered").hidden = !open.length;
  dialog.showModal();
}

async function submit() {
  $("submit-dialog").close();
  showError("");
  await saver.flush();
  if (saver.unsaved().size) {
    showError("Some answers are not saved yet: wait until the connection is back, then submit.");
    return;
  }
  try {
    apply(await api(`/api/v1/worksheets/${ws.id}/submit`, { method: "POST", json: { revision: ws.revision } }), { values: true });
    showState("locked", 0);
  } catch (err) {
    showError(err.message);
  }
}

async function refresh() {
  if (document.hidden || !ws || !ws.can_edit && ws.status === "returned") return;
  try {
    apply(await api(`/api/v1/worksheets/${ws.id}`), { values: true });
  } catch {
    /* offline: the autosave state says so */
  }
}

/** The worksheet to show: the one in the address (staff), else the caller's team's; null when
 * the caller is staff in no team (the team picker is shown instead). Asking first whether the
 * caller has a team keeps a refused request (and its console line) out of a normal load. */
async function chosenWorksheet() {
  const wanted = new URLSearchParams(location.search).get("worksheet");
  const [courses, me] = await Promise.all([staffCourses().catch(() => new Map()), api("/api/v1/me")]);
  if (wanted) {
    const found = await api(`/api/v1/worksheets/${wanted}`);
    if (courses.has(found.course_id)) await showTeamPicker(lab, courses, found.id);
    return found;
  }
  if (me.team_ids.length) return api("/api/v1/worksheets", { method: "POST", json: { lab } });
  if (!courses.size) throw new Error("You are not in a team yet: ask your instructor to put you in one.");
  const count = await showTeamPicker(lab, courses, null);
  $("submit-section").hidden = true;
  $("refresh-evidence").hidden = true;
  for (const id of ["ws-status", "ws-due-line"]) $(id).hidden = true;
  $("staff-note").textContent = count
    ? "You are not in a team: choose a team to see its worksheet."
    : `You are not in a team, and no team has opened its Lab ${lab} worksheet yet.`;
  showState("pick", 0);
  return null;
}

function startSaving() {
  saver = new Autosave({ worksheetId: ws.id, revision: ws.revision, onState: showState,
    onSaved: (next) => apply(next, { values: true }), onConflict: showConflicts, onInvalid: showInvalid });
  apply(ws, { values: true });
  for (const [key, value] of saver.unsaved()) fields.get(key)?.set(value);
  if (saver.unsaved().size) saver.flush();
  else showState(ws.can_edit ? "saved" : ws.status === "returned" ? "returned" : "locked", 0);
}

async function start() {
  try {
    ws = await chosenWorksheet();
    if (!ws) return;
    ctx.worksheetId = ws.id;
    ctx.evidence = await api(`/api/v1/worksheets/${ws.id}/evidence`);
  } catch (err) {
    showError(err.message);
    showState("failed", 0);
    $("submit").disabled = true;
    return;
  }
  render();
  const member = ws.can_edit || !ws.can_grade; // staff outside the team only look
  if (member) startSaving();
  else {
    apply(ws, { values: true });
    showState("readonly", 0);
  }
  form.dataset.worksheetId = String(ws.id);
  form.dataset.ready = "true";
  $("submit").addEventListener("click", confirmSubmit);
  $("submit-confirm").addEventListener("click", submit);
  $("submit-cancel").addEventListener("click", () => $("submit-dialog").close());
  $("refresh-evidence").addEventListener("click", refreshEvidence);
  setInterval(refresh, 15000);
}

start();
