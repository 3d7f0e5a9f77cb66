// The review page: a lab's worksheets of one course, graded one team at a time or one question
// across every team (review-views.js), with the automatic checks' points pre-filled; keys move
// between teams and questions (j / k, n / p; Enter in a points field goes to the next one);
// the gradebook and zip links, and the paper's figures per group. A session picker (the
// course's sessions of the lab) narrows all of it to one lab session.

import { api } from "./api.js";
import { handedIn, questionsOf, store } from "./review-store.js";
import { questionView, teamView } from "./review-views.js";
import { el, teamTitle } from "./worksheet-fields.js";

const $ = (id) => document.getElementById(id);
const sessionQuery = () => ($("session").value ? `&session_id=${$("session").value}` : "");
const pct = (share) => (share == null ? "–" : `${Math.round(share * 100)} %`);
const view = { mode: "team", team: 0, question: 0 };
const STAFF_ROLES = new Set(["instructor", "assistant"]);

function setError(message) {
  $("review-error").textContent = message;
  $("review-error").hidden = !message;
}

function keys() {
  return store.worksheets.length ? questionsOf(store.worksheets[0]) : [];
}

function fillPickers() {
  const total = (ws) => (ws.total_points == null ? "not graded" : `${ws.total_points} / ${ws.max_points}`);
  $("team-pick").replaceChildren(...store.worksheets.map((ws, i) =>
    el("option", { value: i, text: `${teamTitle(ws.team_name)} · ${ws.status} · ${total(ws)}` })));
  $("team-pick").value = String(view.team);
  $("question-pick").replaceChildren(...keys().map((q, i) => el("option", { value: i, text: `${i + 1}. ${q.prompt}` })));
  $("question-pick").value = String(view.question);
}

/** Draw the current view; `message` goes to the page's status line. */
function render(message = "") {
  const count = store.worksheets.length;
  view.team = Math.min(Math.max(view.team, 0), Math.max(count - 1, 0));
  view.question = Math.min(Math.max(view.question, 0), Math.max(keys().length - 1, 0));
  fillPickers();
  for (const id of ["team-nav", "question-nav"]) $(id).hidden = !count;
  $("question-nav").hidden = !count || view.mode !== "question";
  $("team-nav").hidden = !count || view.mode !== "team";
  const redraw = (text) => {
    render(text);
    loadAnalytics().catch((e) => setError(e.message));
  };
  const body = !count ? el("p", { className: "hint", text: "No worksheets for this lab yet." })
    : view.mode === "team" ? teamView(store.worksheets[view.team], redraw)
      : questionView(keys()[view.question].key, redraw);
  $("submissions").replaceChildren(body);
  $("review-note").textContent = message;
  $("review-state").textContent = `${store.worksheets.filter(handedIn).length} of ${count} handed in`;
}

// ---- keyboard: j / k teams, n / p questions; Enter in points goes on; Esc leaves a field ----

function blocks() {
  return [...$("submissions").querySelectorAll(view.mode === "team" ? ".review-question" : ".team-answer")];
}

function focusBlock(step) {
  const all = blocks();
  if (!all.length) return;
  const at = all.findIndex((b) => b.contains(document.activeElement));
  const next = all[Math.min(Math.max(at < 0 ? 0 : at + step, 0), all.length - 1)];
  next.focus();
  next.scrollIntoView({ block: "nearest" });
}

function move(what, step) {
  const teamMode = view.mode === "team";
  if ((what === "team") !== teamMode) return focusBlock(step); // within the view
  if (teamMode) view.team += step;
  else view.question += step;
  render();
  blocks()[0]?.focus();
}

// Where letters are typed (or pick an option): shortcuts stay out of the way there.
const TYPING = 'textarea, select, [contenteditable], input:not([type="radio"], [type="checkbox"], [type="button"])';

function onKey(event) {
  if (event.ctrlKey || event.metaKey || event.altKey) return;
  const field = event.target.closest?.(TYPING);
  if (field) {
    if (event.key === "Escape") field.closest(".review-question, .team-answer")?.focus();
    if (event.key === "Enter" && field.dataset.grade === "points") {
      event.preventDefault();
      const all = [...$("submissions").querySelectorAll('[data-grade="points"]:not(:disabled)')];
      const next = all[all.indexOf(field) + 1];
      if (next) {
        next.focus();
        next.select();
      }
    }
    return;
  }
  const action = { j: ["team", 1], k: ["team", -1], n: ["question", 1], p: ["question", -1] }[event.key];
  if (!action || !store.worksheets.length) return;
  event.preventDefault();
  move(...action);
}

// ---- loading ----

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
  const byName = (a, b) => a.team_name.localeCompare(b.team_name, undefined, { numeric: true });
  store.worksheets = full.filter((w) => w.can_grade && (!session || w.session_id === Number(session))).sort(byName);
  store.drafts.clear();
  view.team = 0;
  view.question = 0;
  render();
  await loadAnalytics();
}

function chooseMode() {
  view.mode = $("mode-question").checked ? "question" : "team";
  render();
}

async function start() {
  try {
    const courses = (await api("/api/v1/courses")).filter((c) => STAFF_ROLES.has(c.my_role));
    if (!courses.length) {
      $("review-state").textContent = "No courses to review";
      return;
    }
    $("course").replaceChildren(...courses.map((c) => el("option", { value: c.id, text: `${c.code} · ${c.title}` })));
    const wanted = new URLSearchParams(location.search).get("course_id");
    if (wanted && courses.some((c) => String(c.id) === wanted)) $("course").value = wanted;
    const reload = (sessions) => (sessions ? loadSessions() : Promise.resolve()).then(load).catch((e) => setError(e.message));
    for (const s of [$("course"), $("lab")]) s.addEventListener("change", () => reload(true));
    $("session").addEventListener("change", () => reload(false));
    for (const r of [$("mode-team"), $("mode-question")]) r.addEventListener("change", chooseMode);
    $("team-pick").addEventListener("change", () => { view.team = Number($("team-pick").value); render(); });
    $("question-pick").addEventListener("change", () => { view.question = Number($("question-pick").value); render(); });
    $("prev-team").addEventListener("click", () => move("team", -1));
    $("next-team").addEventListener("click", () => move("team", 1));
    $("prev-question").addEventListener("click", () => move("question", -1));
    $("next-question").addEventListener("click", () => move("question", 1));
    document.addEventListener("keydown", onKey);
    window.addEventListener("beforeunload", (event) => {
      if ([...store.drafts.values()].some((d) => d.size)) event.preventDefault(); // unsaved grades
    });
    await loadSessions();
    await load();
  } catch (err) {
    setError(err.message);
  }
}

start();
