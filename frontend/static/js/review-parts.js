// The pieces both review views draw: a team's answer to a question (with its automatic check and
// its evidence plots) and the grade inputs (points, "matched", comment), pre-filled with the
// check's suggestion and marked as such until saved.

import { edit, gradeOf } from "./review-store.js";
import { evidencePlot } from "./evidence-plot.js";
import { describe, el, modelLabel, runLabel } from "./worksheet-fields.js";

const EVIDENCE = new Set(["run", "plot", "model"]);

/** "expected 8.34 ± 15 %", "expected: increases linearly", "model answer: …" or "". */
export function expectedText(q) {
  if (q.kind === "number" && q.expected != null) return `expected ${q.expected} ± ${q.relative ? `${Math.round(q.tolerance * 100)} %` : q.tolerance}`;
  if (q.kind === "choice" && q.expected) return `expected: ${describe(q, q.expected)}`;
  if (q.kind === "text" && q.model_answer) return `model answer: ${q.model_answer}`;
  return "";
}

function evidenceOf(ws, q, value) {
  if (value == null || !EVIDENCE.has(q.kind)) return null;
  const box = el("div", { className: "evidence" });
  const runs = new Map(ws.evidence.runs.map((r) => [r.id, r]));
  const plots = q.kind === "run" ? value.map((id) => [id, "angle"]) : q.kind === "plot" ? [[value.run_id, value.plot]] : [];
  for (const [id, plot] of plots) {
    const target = el("div", { className: "evidence-plot", "data-evidence-run": id });
    box.append(el("p", { className: "hint", text: runs.has(id) ? runLabel(runs.get(id)) : `run #${id}` }), target);
    evidencePlot(target, ws.id, id, plot, { height: 160 });
  }
  if (q.kind === "model") {
    const m = ws.evidence.models.find((row) => row.id === value);
    box.append(el("p", { text: m ? modelLabel(m) : `model #${value}` }));
  }
  return box;
}

/** The team's answer with the check's verdict ("✓ right" / "✗ wrong") and its evidence. */
export function answerOf(ws, q) {
  const answer = ws.answers[q.key];
  const value = answer ? answer.value : null;
  const verdict = answer && answer.correct != null
    ? el("span", { className: "check", "data-correct": String(answer.correct), text: answer.correct ? " ✓ right" : " ✗ wrong" })
    : null;
  return el("div", { className: "answer-box" },
    el("p", { className: "answer" }, el("span", { text: describe(q, value) }), verdict),
    evidenceOf(ws, q, value));
}

function markSuggested(points, tag, suggested) {
  points.classList.toggle("suggested", suggested);
  tag.hidden = !suggested;
}

/** Points, "matched" and comment for question `q` of `ws`; `label`: whose answer it is. */
export function gradeInputs(ws, q, label, onChange) {
  const id = `g-${ws.id}-${q.key}`;
  const grade = gradeOf(ws, q.key);
  const points = el("input", { type: "number", step: "0.5", min: 0, max: q.points, id: `${id}-points`,
    "data-grade": "points", inputmode: "decimal", "aria-describedby": `${id}-tag` });
  points.value = grade.points ?? "";
  const tag = el("span", { className: "suggested-tag", id: `${id}-tag`, title: "the automatic check's points, until you save", text: "suggested", hidden: !grade.suggested });
  markSuggested(points, tag, grade.suggested);
  points.addEventListener("input", () => {
    edit(ws.id, q.key, { points: points.value === "" ? null : Number(points.value) });
    markSuggested(points, tag, false);
    onChange();
  });
  const comment = el("textarea", { rows: 1, id: `${id}-comment`, "data-grade": "comment", "aria-label": `Comment on ${label}`, placeholder: "Comment" });
  comment.value = grade.comment || "";
  comment.addEventListener("input", () => { edit(ws.id, q.key, { comment: comment.value }); onChange(); });
  const matched = el("input", { type: "checkbox", id: `${id}-matched`, "data-grade": "matched" });
  matched.checked = grade.matched === true;
  matched.addEventListener("change", () => { edit(ws.id, q.key, { matched: matched.checked ? true : null }); onChange(); });
  const disabled = ws.status === "open";
  for (const input of [points, comment, matched]) input.disabled = disabled;
  return el("div", { className: "grade-inputs", "data-key": q.key },
    el("label", { for: points.id, text: `Points (of ${q.points})` }), points, tag,
    EVIDENCE.has(q.kind) ? null : el("label", { className: "choice", for: matched.id }, matched, "matches expected"),
    comment);
}
