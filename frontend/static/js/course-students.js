// The class list of a course's page (its staff): every student with their group and team, found
// by name or listed without a team; *Reset password* (instructors) and *Revoke tokens*. The
// course's instructors move a student to another team (or out of any) with a select and *Move*:
// keyboard-friendly, and the API's refusal (a full team) is shown below that student's select.

import { api } from "./api.js";
import { slotFor } from "./course-controls.js";
import { button, cell, el } from "./people-ui.js";

const $ = (id) => document.getElementById(id);

function say(id, text) {
  $(id).textContent = text;
  $(id).hidden = !text;
}

async function resetPassword(student) {
  if (!window.confirm(`Reset the password of ${student.username}? Their sessions and API tokens end now.`)) return;
  say("students-error", "");
  try {
    const reply = await api(`/api/v1/users/${student.id}/password-reset`, { method: "POST" });
    $("reset-user").textContent = reply.username;
    $("reset-password").textContent = reply.temporary_password;
    $("reset-copied").textContent = "";
    $("reset-result").hidden = false;
  } catch (err) {
    say("students-error", `Cannot reset the password: ${err.message}`);
  }
}

async function revokeTokens(student) {
  say("students-error", "");
  try {
    const reply = await api(`/api/v1/users/${student.id}/tokens/revoke`, { method: "POST" });
    say("students-status", `Revoked ${reply.tokens_revoked} API token(s) of ${reply.username}.`);
  } catch (err) {
    say("students-error", `Cannot revoke the tokens: ${err.message}`);
  }
}

function teamLabel(t) {
  const where = t.group ? ` (${t.group})` : "";
  const size = t.members.length >= t.max_members ? "full" : `${t.members.length}/${t.max_members}`;
  return `${t.name}${where} · ${size}`;
}

function moveControl(s, teams, ctx) {
  const key = `move-${s.id}`;
  const select = el("select", { id: key, dataset: { key } },
    el("option", { value: "" }, "— no team —"),
    ...teams.map((t) => el("option", { value: String(t.id), selected: t.id === s.team_id }, teamLabel(t))));
  const slot = slotFor(key, select);
  const go = el("button", { type: "submit", dataset: { key: `${key}-button` }, attrs: { "aria-label": `Move ${s.username}` } }, "Move");
  const form = el("form", { className: "move-form", noValidate: true },
    el("label", { htmlFor: key, className: "visually-hidden" }, `Team of ${s.username}`), select, go, slot);
  form.addEventListener("submit", (event) => {
    event.preventDefault();
    const teamId = select.value ? Number(select.value) : null;
    if (teamId === s.team_id) return ctx.refuse(slot, select, "Choose another team first.");
    const name = teams.find((t) => t.id === teamId)?.name;
    const moved = ctx.attempt(slot, select, () => api(`${ctx.base}/students/${s.id}/team`, { method: "PUT", json: { team_id: teamId } }), {
      done: name ? `${s.username} is now in ${name}.` : `${s.username} is in no team now.`,
    });
    moved.then((ok) => {
      if (!ok) select.value = s.team_id == null ? "" : String(s.team_id); // still where they were
    });
  });
  return form;
}

function studentRow(s, teams, ctx) {
  const tr = document.createElement("tr");
  tr.dataset.username = s.username;
  tr.dataset.search = [s.username, s.display_name, s.email, s.group, s.team].filter(Boolean).join(" ").toLowerCase();
  tr.dataset.free = String(s.team_id == null);
  const actions = el("div", { className: "row-actions" });
  if (ctx.role === "instructor") actions.append(button("Reset password", () => resetPassword(s)));
  actions.append(button("Revoke tokens", () => revokeTokens(s)));
  const team = ctx.role === "instructor" ? moveControl(s, teams, ctx) : s.team;
  tr.append(cell(s.username, "name"), cell(s.display_name), cell(s.email), cell(s.group), cell(team), cell(actions));
  return tr;
}

function applyFilter() {
  const text = $("students-find").value.trim().toLowerCase();
  const freeOnly = $("students-free").checked;
  let shown = 0;
  for (const tr of $("students").tBodies[0].rows) {
    tr.hidden = (Boolean(text) && !tr.dataset.search.includes(text)) || (freeOnly && tr.dataset.free !== "true");
    shown += tr.hidden ? 0 : 1;
  }
  return shown;
}

/** Wire the class list; returns `draw(students, teams)`. */
export function setupStudents(ctx) {
  const count = (total) => {
    const shown = applyFilter();
    $("students-count").textContent = shown === total ? `${total} students` : `${shown} of ${total} students`;
  };
  let total = 0;
  $("students-find").addEventListener("input", () => count(total));
  $("students-free").addEventListener("change", () => count(total));
  return function draw(students, teams) {
    const sorted = [...teams].sort((a, b) => a.name.localeCompare(b.name, undefined, { numeric: true }));
    $("students").tBodies[0].replaceChildren(...students.map((s) => studentRow(s, sorted, ctx)));
    total = students.length;
    count(total);
  };
}
