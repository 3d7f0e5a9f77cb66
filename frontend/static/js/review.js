// The review page: a lab's worksheets side by side (one column per team, questions in the same
// order), each answer with its automatic check and its evidence drawn from the stored runs,
// points / comment / "matched" per question, save and return; the gradebook and zip links, and
// the paper's figures per group. A session picker (the course's sessions of the lab) narrows
// all of it to one lab session.

import { api } from "./api.js";
import { evidencePlot } from "./evidence-plot.js";
import { describe, el, modelLabel, runLabel } from "./worksheet-fields.js";

const $ = (id) => document.getElementById(id);
const sessionQuery = () => ($("session").value ? `&session_id=${$("session").value}` : "");
const pct = (share) => (share == null ? "–" : `${Math.round(share * 100)} %`);

function setError(message) {
  $("review-error").textContent = message;
  $("review-error").hidden = !message;
}

function evidenceOf(ws, q, value) {
  if (value == null) return null;
  const box = el("div", { className: "evidence" });
  const runs = new Map(ws.evidence.runs.map((r) => [r.id, r]));
  const plots = q.kind === "run" ? value.map((id) => [id, "angle"]) : q.kind === "plot" ? [[value.run_id, value.plot]] : [];
  for (const [id, plot] of plots) {
    const target = el("div", { className: "evidence-plot", "data-evidence-run": id });
    box.append(el("p", { className: "hint", text: runs.has(id) ? runLabel(runs.get(id)) : `run #${id}` }), target);
    evidencePlot(target, ws.id, id, plot);
  }
  if (q.kind === "model") {
    const m = ws.evidence.models.find((row) => row.id === value);
    box.append(el("p", { text: m ? modelLabel(m) : `model #${value}` }));
  }
  return box;
}

function expected(q) {
  if (q.kind === "number" && q.expected != null) return `expected ${q.expected} ± ${q.relative ? `${Math.round(q.tolerance * 100)} %` : q.tolerance}`;
  if (q.kind === "choice" && q.expected) return `expected: ${describe(q, q.expected)}`;
  if (q.kind === "text" && q.model_answer) return `model answer: ${q.model_answer}`;
  return "";
}

function gradeInputs(ws, q, answer) {
  const id = `g-${ws.id}-${q.key}`;
  const grade = (answer && answer.grade) || { points: null, comment: "", matched: null };
  const points = el("input", { type: "number", step: "0.5", min: 0, max: q.points, id: `${id}-points`, "data-grade": "points", value: grade.points ?? "" });
  const comment = el("textarea", { rows: 2, id: `${id}-comment`, "data-grade": "comment", "aria-label": `Comment on ${q.key}` });
  comment.value = grade.comment || "";
  const matched = el("input", { type: "checkbox", id: `${id}-matched`, "data-grade": "matched" });
  matched.checked = grade.matched === true;
  const evidence = ["run", "plot", "model"].includes(q.kind);
  return el("div", { className: "grade-inputs", "data-key": q.key },
    el("label", { for: points.id, text: `Points (of ${q.points})` }), points,
    evidence ? null : el("label", { className: "choice", for: matched.id }, matched, "matches the expected observation"),
    comment);
}

function answerCell(ws, q) {
  const answer = ws.answers[q.key];
  const value = answer ? answer.value : null;
  const check = answer && answer.correct != null ? el("span", { className: "check", "data-correct": String(answer.correct), text: answer.correct ? " ✓" : " ✗" }) : null;
  return el("div", { className: "review-question", "data-key": q.key },
    el("p", { className: "prompt", text: q.prompt }),
    el("p", { className: "answer" }, el("span", { text: describe(q, value) }), check),
    expected(q) ? el("p", { className: "hint", text: expected(q) }) : null,
    evidenceOf(ws, q, value),
    gradeInputs(ws, q, answer));
}

function collectGrades(card) {
  const grades = {};
  for (const box of card.querySelectorAll(".grade-inputs")) {
    const points = box.querySelector('[data-grade="points"]').value;
    grades[box.dataset.key] = {
      points: points === "" ? null : Number(points),
      comment: box.querySelector('[data-grade="comment"]').value,
      matched: box.querySelector('[data-grade="matched"]')?.checked ? true : null,
    };
  }
  return grades;
}

function card(ws) {
  const status = el("span", { className: `status status-${ws.status}`, text: ws.status });
  const total = el("p", { className: "summary", text: `Total: ${ws.total_points ?? "–"} / ${ws.max_points}` });
  const save = el("button", { type: "button", className: "primary", "data-action": "save", text: "Save grades" });
  const back = el("button", { type: "button", "data-action": "return", text: "Return to team" });
  const reopen = el("button", { type: "button", "data-action": "reopen", text: "Reopen for the team" });
  const due = el("input", { type: "datetime-local", "aria-label": "New deadline (optional)", "data-reopen-due": "" });
  const note = el("p", { className: "hint", role: "status" });
  const node = el("article", { className: "card submission", "data-worksheet": ws.id, "data-team": ws.team_name },
    el("div", { className: "card-head" }, el("h2", { text: `Team ${ws.team_name}` }), status),
    el("p", { className: "hint", text: ws.submitted_at ? `Submitted ${new Date(ws.submitted_at).toLocaleString()}` : "Not submitted" }),
    total,
    ...ws.sections.flatMap((s) => [el("h3", { text: s.title }), ...s.questions.map((q) => answerCell(ws, q))]),
    el("div", { className: "actions" }, save, back),
    el("div", { className: "actions" }, reopen, due), note);
  const act = async (action) => {
    note.textContent = "…";
    try {
      const url = `/api/v1/worksheets/${ws.id}`;
      const next = action === "save"
        ? await api(`${url}/grades`, { method: "PUT", json: { grades: collectGrades(node) } })
        : action === "reopen"
          ? await api(`${url}/reopen`, { method: "POST", json: due.value ? { due_at: new Date(due.value).toISOString() } : {} })
          : await api(`${url}/return`, { method: "POST" });
      status.textContent = next.status;
      status.className = `status status-${next.status}`;
      total.textContent = `Total: ${next.total_points ?? "–"} / ${next.max_points}`;
      note.textContent = { save: "Grades saved.", return: "Returned to the team.", reopen: "Reopened: the team can edit it again." }[action];
      for (const b of [save, back]) b.disabled = next.status === "open";
      loadAnalytics();
    } catch (err) {
      note.textContent = err.message;
    }
  };
  save.addEventListener("click", () => act("save"));
  back.addEventListener("click", () => act("return"));
  reopen.addEventListener("click", () => act("reopen"));
  const open = ws.status === "open";
  for (const b of [save, back]) b.disabled = open;
  if (open) note.textContent = "Still open: grade it once the team has submitted.";
  return node;
}

async function loadAnalytics() {
  const course = $("course").value;
  if (!course) return;
  const report = await api(`/api/v1/courses/${course}/worksheet-analytics?lab=${$("lab").value}${sessionQuery()}`);
  $("analytics").tBodies[0].replaceChildren(...[...report.groups, report.total].map((g) => el("tr", {},
    el("th", { scope: "row", text: g.group_name }), el("td", { className: "num", text: g.teams }),
    el("td", { className: "num", text: g.submitted }), el("td", { className: "num", text: pct(g.finished_in_time_share) }),
    el("td", { className: "num", text: pct(g.observations_match_share) }), el("td", { className: "num", text: g.awaiting_review }),
    el("td", { className: "num", text: g.time_on_task_median_min == null ? "–" : `${g.time_on_task_median_min} min` }))));
}

// The course's sessions of the chosen lab, keeping the choice when it is still listed.
async function loadSessions() {
  const picker = $("session");
  const kept = picker.value;
  const lab = Number($("lab").value);
  let sessions = [];
  try {
    sessions = (await api(`/api/v1/sessions?course_id=${$("course").value}`)).filter((s) => s.lab === lab);
  } catch {
    sessions = []; // no calendar for this course: everything, unfiltered
  }
  const when = (s) => new Date(s.starts_at).toLocaleString([], { dateStyle: "short", timeStyle: "short" });
  picker.replaceChildren(el("option", { value: "", text: "All sessions" }),
    ...sessions.map((s) => el("option", { value: s.id, text: `${s.group_name} · ${when(s)}${s.title ? ` · ${s.title}` : ""}` })));
  picker.value = sessions.some((s) => String(s.id) === kept) ? kept : "";
}

async function load() {
  setError("");
  const course = $("course").value;
  const lab = $("lab").value;
  const session = $("session").value;
  $("gradebook").href = `/api/v1/courses/${course}/gradebook.csv?lab=${lab}${sessionQuery()}`;
  $("runs-zip").href = `/api/v1/courses/${course}/worksheet-runs.zip?lab=${lab}${sessionQuery()}`;
  $("templates-link").href = `/courses/${course}/worksheets?lab=${lab}`;
  const list = await api(`/api/v1/worksheets?course_id=${course}&lab=${lab}`);
  const full = await Promise.all(list.map((w) => api(`/api/v1/worksheets/${w.id}`)));
  const shown = full.filter((w) => w.can_grade && (!session || w.session_id === Number(session)));
  $("submissions").replaceChildren(...(shown.length ? shown.map(card) : [el("p", { className: "hint", text: "No worksheets for this lab yet." })]));
  $("review-state").textContent = `${shown.filter((w) => w.status !== "open").length} of ${shown.length} handed in`;
  await loadAnalytics();
}

async function start() {
  try {
    const all = await api("/api/v1/worksheets");
    const courses = [...new Set(all.map((w) => w.course_id))];
    const wanted = new URLSearchParams(location.search).get("course_id");
    if (wanted && !courses.includes(Number(wanted))) courses.unshift(Number(wanted));
    if (!courses.length) {
      $("review-state").textContent = "No worksheets yet";
      return;
    }
    $("course").replaceChildren(...courses.map((c) => el("option", { value: c, text: `Course ${c}` })));
    if (wanted) $("course").value = wanted;
    const reload = (sessions) => (sessions ? loadSessions() : Promise.resolve()).then(load).catch((e) => setError(e.message));
    for (const s of [$("course"), $("lab")]) s.addEventListener("change", () => reload(true));
    $("session").addEventListener("change", () => reload(false));
    await loadSessions();
    await load();
  } catch (err) {
    setError(err.message);
  }
}

start();
