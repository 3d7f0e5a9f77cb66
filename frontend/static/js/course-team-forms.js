// The "New group" and "New team" forms of a course's page (its instructors). A 422 is shown
// beside the field it names; the group form's only field also shows its 409 (a taken name), the
// team form shows a 409 (a taken name, a student already in another team) below the form.

import { api } from "./api.js";
import { clearForm, refuse, showFormError } from "./course-controls.js";

const $ = (id) => document.getElementById(id);

function usernames(text) {
  return text.split(/[\s,;]+/).filter(Boolean);
}

async function addGroup(base, changed) {
  const form = $("group-form");
  clearForm(form, $("group-form-error"));
  const name = $("group-name").value.trim();
  if (!name) return refuse($("group-name-error"), $("group-name"), "Give the group a name, e.g. A.");
  try {
    await api(`${base}/groups`, { method: "POST", json: { name } });
  } catch (err) {
    if (err.status === 409) return refuse($("group-name-error"), $("group-name"), err);
    return showFormError(form, $("group-form-error"), err);
  }
  $("group-name").value = "";
  await changed(`Group ${name} added.`, "group-name");
}

async function addTeam(base, changed) {
  const form = $("team-form");
  clearForm(form, $("team-form-error"));
  const name = $("team-name").value.trim();
  if (!name) return refuse($("team-name-error"), $("team-name"), "Give the team a name, e.g. Team 1.");
  const groupId = $("team-group").value ? Number($("team-group").value) : null;
  const members = usernames($("team-members").value);
  try {
    await api(`${base}/teams`, { method: "POST", json: { name, group_id: groupId, members } });
  } catch (err) {
    return showFormError(form, $("team-form-error"), err);
  }
  $("team-name").value = "";
  $("team-members").value = "";
  await changed(`${name} added.`, "team-name");
}

/** Wire both forms; `changed(message, focusId)` reloads the page and says what happened. */
export function setupTeamForms(base, changed) {
  $("team-forms").hidden = false;
  $("group-form").addEventListener("submit", (event) => {
    event.preventDefault();
    addGroup(base, changed);
  });
  $("team-form").addEventListener("submit", (event) => {
    event.preventDefault();
    addTeam(base, changed);
  });
}
