// The LMS gradebook of one worksheet on the review page (courses launched from an LMS): each
// member's grade on its way to the LMS (pending, posted or failed, with the attempts and the
// last error) and "Post again" for the ones not in it. Nothing shows outside LMS courses.

import { api } from "./api.js";
import { el } from "./worksheet-fields.js";

const STATE = { pending: "waiting to be posted", posted: "in the LMS", failed: "not posted: gave up" };

function line(score) {
  const parts = [`${score.display_name || score.username}: ${score.score} / ${score.maximum}, ${STATE[score.state]}`];
  if (score.state === "pending" && score.attempts) {
    parts.push(`attempt ${score.attempts + 1} at ${new Date(score.next_attempt_at).toLocaleTimeString()}`);
  }
  if (score.last_error) parts.push(score.last_error);
  return el("li", { "data-lms-state": score.state, "data-username": score.username, text: parts.join(" · ") });
}

function draw(box, worksheetId, scores) {
  if (!scores.length) {
    box.hidden = true;
    return;
  }
  const retry = el("button", { type: "button", text: "Post again", "data-action": "lms-retry" });
  retry.hidden = scores.every((s) => s.state === "posted");
  retry.addEventListener("click", async () => {
    retry.disabled = true;
    draw(box, worksheetId, await api(`/api/v1/lti/worksheets/${worksheetId}/scores/retry`, { method: "POST" }));
  });
  const latest = scores.filter((s) => s.returned_at === scores[0].returned_at);
  box.replaceChildren(el("h3", { text: "LMS gradebook" }), el("ul", {}, ...latest.map(line)), retry);
  box.hidden = false;
}

/** A box that fills itself with the worksheet's LMS grades (hidden when it has none). */
export function lmsGrades(worksheetId) {
  const box = el("div", { className: "lms-grades", "data-lms-grades": worksheetId, hidden: true });
  api(`/api/v1/lti/worksheets/${worksheetId}/scores`)
    .then((scores) => draw(box, worksheetId, scores))
    .catch(() => {
      box.hidden = true; // not a grader of it, or the API is away: the rest of the page stands
    });
  return box;
}
