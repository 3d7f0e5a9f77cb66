// A course's page: teams and groups for everyone in it; the class list with password resets and
// token revocation for its staff; the class-list import for its instructors; the staff card
// (course-staff.js) and a link to the worksheet forms.

import { api } from "./api.js";
import { setupImport } from "./course-import.js";
import { setupStaff } from "./course-staff.js";
import { button, cell, copyText } from "./people-ui.js";

const $ = (id) => document.getElementById(id);
const courseId = Number($("course").dataset.courseId);
const base = `/api/v1/courses/${courseId}`;
let role = "student";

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

function studentRow(s) {
  const tr = document.createElement("tr");
  tr.dataset.username = s.username;
  const actions = document.createElement("div");
  actions.className = "row-actions";
  if (role === "instructor") actions.append(button("Reset password", () => resetPassword(s)));
  actions.append(button("Revoke tokens", () => revokeTokens(s)));
  tr.append(cell(s.username, "name"), cell(s.display_name), cell(s.email), cell(s.group), cell(s.team), cell(actions));
  return tr;
}

function teamRow(t) {
  const tr = document.createElement("tr");
  tr.dataset.team = t.name;
  const names = t.members.map((m) => (m.display_name && m.display_name !== m.username ? `${m.display_name} (${m.username})` : m.username));
  tr.append(cell(t.name, "name"), cell(t.group), cell(names.join(", ") || "–"));
  return tr;
}

async function loadTables() {
  const [teams, groups] = await Promise.all([api(`${base}/teams`), api(`${base}/groups`)]);
  $("teams").tBodies[0].replaceChildren(...teams.map(teamRow));
  $("teams-empty").hidden = teams.length > 0;
  $("groups").textContent = groups.map((g) => g.name).join(", ") || "none yet";
  if (role === "student") return;
  const students = await api(`${base}/students`);
  $("students").tBodies[0].replaceChildren(...students.map(studentRow));
  $("students-count").textContent = `${students.length} students`;
}

async function reload() {
  try {
    await loadTables();
  } catch (err) {
    say("course-error", `Cannot load the course: ${err.message}`);
  }
}

async function start() {
  let course;
  try {
    course = await api(base);
  } catch (err) {
    say("course-error", err.status === 404 ? "There is no such course, or you have no part in it." : err.message);
    return;
  }
  role = course.my_role;
  $("course-title").textContent = `${course.code} · ${course.title}`;
  document.title = `${course.code} · nxtlab`;
  $("course-role").textContent = `You are ${role === "assistant" ? "an assistant" : `${role === "instructor" ? "an instructor" : "a student"}`} of this course.`;
  $("students-card").hidden = role === "student";
  $("import-card").hidden = role !== "instructor";
  if (role === "instructor") setupImport(courseId, reload);
  $("course-links").hidden = role === "student";
  setupStaff(courseId, role);
  $("reset-copy").addEventListener("click", () =>
    copyText($("reset-password").textContent, $("reset-copied"), $("reset-password")),
  );
  await reload();
}

start();
