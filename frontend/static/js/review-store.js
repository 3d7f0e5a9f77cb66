// What the review page knows: the lab's worksheets (as the API returned them) and the grader's
// edits not yet saved (drafts). A question's grade is its draft, else the saved grade, else the
// points the automatic check suggests (marked as suggested until saved). Both views (by team,
// by question) read and write through here, so switching views loses nothing.

import { api } from "./api.js";

export const store = {
  worksheets: [], // shown, in team order
  drafts: new Map(), // worksheet id → Map(question key → {points?, comment?, matched?})
};

/** Every question of a worksheet, in the order of its form. */
export function questionsOf(ws) {
  return ws.sections.flatMap((s) => s.questions);
}

/** The grade shown for question `key` of `ws`: {points, comment, matched, suggested}. */
export function gradeOf(ws, key) {
  const saved = (ws.answers[key] && ws.answers[key].grade) || {};
  const draft = (store.drafts.get(ws.id) || new Map()).get(key) || {};
  const suggestion = ws.suggested_points ? ws.suggested_points[key] : undefined;
  const suggested = saved.points == null && !("points" in draft) && suggestion !== undefined;
  return {
    points: "points" in draft ? draft.points : saved.points ?? (suggested ? suggestion : null),
    comment: draft.comment ?? saved.comment ?? "",
    matched: "matched" in draft ? draft.matched : saved.matched ?? null,
    suggested,
  };
}

/** Record the grader's change of question `key` of worksheet `wsId`. */
export function edit(wsId, key, patch) {
  if (!store.drafts.has(wsId)) store.drafts.set(wsId, new Map());
  const drafts = store.drafts.get(wsId);
  drafts.set(key, { ...(drafts.get(key) || {}), ...patch });
}

/** Unsaved changes of `ws` (of question `key` only, if given). */
export function unsaved(ws, key) {
  const drafts = store.drafts.get(ws.id);
  if (!drafts) return 0;
  return key ? (drafts.has(key) ? 1 : 0) : drafts.size;
}

/** Save the grades shown for `keys` of `ws` (suggestions included); the worksheet as saved. */
export async function saveGrades(ws, keys) {
  const grades = Object.fromEntries(keys.map((key) => {
    const { points, comment, matched } = gradeOf(ws, key);
    return [key, { points, comment, matched }];
  }));
  const next = await api(`/api/v1/worksheets/${ws.id}/grades`, { method: "PUT", json: { grades } });
  const drafts = store.drafts.get(ws.id);
  for (const key of keys) drafts?.delete(key);
  return replace(next);
}

/** Put the server's newer copy of a worksheet in place of the old one. */
export function replace(next) {
  const i = store.worksheets.findIndex((w) => w.id === next.id);
  if (i >= 0) store.worksheets[i] = next;
  return next;
}

/** Whether the team handed the worksheet in (only then is it graded). */
export const handedIn = (ws) => ws.status !== "open";
