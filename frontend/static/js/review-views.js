// The two ways to grade on the review page: one team's worksheet at a time (every question,
// then save, return or reopen), or one question across every team (each team's answer, check,
// evidence and points, saved together).

import { api } from "./api.js";
import { lmsGrades } from "./lti-grades.js";
import { answerOf, expectedText, gradeInputs } from "./review-parts.js";
import { handedIn, questionsOf, replace, saveGrades, store, unsaved } from "./review-store.js";
import { el, teamTitle } from "./worksheet-fields.js";

const total = (ws) => `Total: ${ws.total_points ?? "–"} / ${ws.max_points}`;
const status = (ws) => el("span", { className: `status status-${ws.status}`, text: ws.status });
const NOTES = { save: "Grades saved.", return: "Returned to the team.", reopen: "Reopened: the team can edit it again." };

function unsavedNote(note, count) {
  note.textContent = count ? `${count} unsaved change${count === 1 ? "" : "s"}` : "";
}

function questionRow(ws, q, onChange) {
  const expected = expectedText(q);
  return el("div", { className: "review-question", "data-key": q.key, tabindex: -1 },
    el("div", { className: "rq-main" },
      el("p", { className: "prompt" }, q.prompt, el("span", { className: "points", text: ` · ${q.points} pt` })),
      answerOf(ws, q),
      expected ? el("p", { className: "hint", text: expected }) : null),
    gradeInputs(ws, q, q.key, onChange));
}

function teamActions(ws, note, done) {
  const save = el("button", { type: "button", className: "primary", "data-action": "save", text: "Save grades" });
  const back = el("button", { type: "button", "data-action": "return", text: "Return to team" });
  const reopen = el("button", { type: "button", "data-action": "reopen", text: "Reopen for the team" });
  const due = el("input", { type: "datetime-local", "aria-label": "New deadline (optional)", "data-reopen-due": "" });
  const url = `/api/v1/worksheets/${ws.id}`;
  const run = {
    save: () => saveGrades(ws, questionsOf(ws).map((q) => q.key)),
    return: () => api(`${url}/return`, { method: "POST" }),
    reopen: () => api(`${url}/reopen`, { method: "POST", json: due.value ? { due_at: new Date(due.value).toISOString() } : {} }),
  };
  const act = async (action) => {
    note.textContent = "…";
    try {
      replace(await run[action]());
      done(NOTES[action]);
    } catch (err) {
      note.textContent = err.message;
    }
  };
  save.addEventListener("click", () => act("save"));
  back.addEventListener("click", () => act("return"));
  reopen.addEventListener("click", () => act("reopen"));
  for (const b of [save, back]) b.disabled = !handedIn(ws);
  return el("div", { className: "actions review-actions" }, save, back, reopen, due);
}

/** One team's worksheet; `done(message)` redraws after a save, return or reopen. */
export function teamView(ws, done) {
  const note = el("p", { className: "hint", role: "status" });
  const changed = () => unsavedNote(note, unsaved(ws));
  const when = ws.submitted_at ? `Submitted ${new Date(ws.submitted_at).toLocaleString()}` : "Not submitted";
  const node = el("article", { className: "card submission", "data-worksheet": ws.id, "data-team": ws.team_name },
    el("div", { className: "card-head" }, el("h2", { text: teamTitle(ws.team_name) }),
      el("a", { href: `/labs/${ws.lab}/worksheet?worksheet=${ws.id}`, className: "team-page", text: "Its worksheet page" }), status(ws)),
    el("p", { className: "hint" }, `${when} · `, el("span", { className: "summary", text: total(ws) })),
    ...ws.sections.flatMap((s) => [el("h3", { text: s.title }), ...s.questions.map((q) => questionRow(ws, q, changed))]),
    teamActions(ws, note, done), note, lmsGrades(ws.id));
  if (!handedIn(ws)) note.textContent = "Still open: grade it once the team has submitted.";
  else changed();
  return node;
}

/** Question `key` across every team shown; `done(message)` redraws after the save. */
export function questionView(key, done) {
  const q = store.worksheets.map((ws) => questionsOf(ws).find((x) => x.key === key)).find(Boolean);
  const note = el("p", { className: "hint", role: "status" });
  const graded = store.worksheets.filter(handedIn);
  const changed = () => unsavedNote(note, graded.reduce((n, ws) => n + unsaved(ws, key), 0));
  const rows = store.worksheets.map((ws) => el("article", { className: "team-answer", "data-worksheet": ws.id, "data-team": ws.team_name, tabindex: -1 },
    el("div", { className: "team-answer-head" }, el("h3", { text: teamTitle(ws.team_name) }), status(ws), el("span", { className: "summary hint", text: total(ws) })),
    answerOf(ws, q), gradeInputs(ws, q, teamTitle(ws.team_name), changed)));
  const save = el("button", { type: "button", className: "primary", "data-action": "save-question", text: "Save this question's grades" });
  save.disabled = !graded.length;
  save.addEventListener("click", async () => {
    note.textContent = "…";
    try {
      await Promise.all(graded.map((ws) => saveGrades(ws, [key])));
      done(`Saved for ${graded.length} team${graded.length === 1 ? "" : "s"}.`);
    } catch (err) {
      note.textContent = err.message;
    }
  });
  const expected = expectedText(q);
  return el("section", { className: "card by-question", "data-key": key, "aria-labelledby": "question-title" },
    el("h2", { id: "question-title" }, q.prompt, el("span", { className: "points", text: ` · ${q.points} pt` })),
    expected ? el("p", { className: "hint", text: expected }) : null,
    ...rows, el("div", { className: "actions" }, save), note);
}
