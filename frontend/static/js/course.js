// A course's page: its groups and teams for everyone in it (course-teams.js; its instructors
// edit them); the class list for its staff (course-students.js); the class-list import for its
// instructors; the staff card (course-staff.js), camera recording (course-video.js) and a link to
// the worksheet forms. After every change the page is drawn again from the API, the focus and
// open editors kept where they were.

import { api } from "./api.js";
import { actions } from "./course-controls.js";
import { setupImport } from "./course-import.js";
import { setupStaff } from "./course-staff.js";
import { setupStudents } from "./course-students.js";
import { setupTeamForms } from "./course-team-forms.js";
import { setupTeams } from "./course-teams.js";
import { setupVideo } from "./course-video.js";
import { copyText } from "./people-ui.js";

const $ = (id) => document.getElementById(id);
const courseId = Number($("course").dataset.courseId);
const base = `/api/v1/courses/${courseId}`;
let role = "student";
let drawTeams = () => {};
let drawStudents = () => {};

function say(id, text) {
  $(id).textContent = text;
  $(id).hidden = !text;
}

async function loadTables() {
  const [teams, groups] = await Promise.all([api(`${base}/teams`), api(`${base}/groups`)]);
  const students = role === "student" ? null : await api(`${base}/students`);
  drawTeams({ teams, groups, students });
  if (students) drawStudents(students, teams);
}

function byKey(key) {
  return document.querySelector(`[data-key="${CSS.escape(key)}"]`) || document.getElementById(key);
}

/** Draw the page again; then focus `focus` (a data-key or id), else what had the focus. */
async function reload({ focus } = {}) {
  const had = document.activeElement?.dataset?.key;
  const open = [...document.querySelectorAll("details[open][data-key]")].map((d) => d.dataset.key);
  try {
    await loadTables();
  } catch (err) {
    say("course-error", `Cannot load the course: ${err.message}`);
    return;
  }
  for (const key of open) {
    const details = byKey(key);
    if (details) details.open = true;
  }
  const target = (focus && byKey(focus)) || (had && byKey(had));
  if (target) target.focus();
}

function setupEditing() {
  const teamsCtx = { base, canEdit: role === "instructor", ...actions({ status: $("teams-status"), reload }) };
  drawTeams = setupTeams(teamsCtx);
  if (role === "student") {
    $("teams-title").textContent = "Your team";
    $("teams-filter").hidden = true;
    $("teams-count").hidden = true;
    return;
  }
  drawStudents = setupStudents({ base, role, ...actions({ status: $("students-status"), reload }) });
  if (role !== "instructor") return;
  setupTeamForms(base, async (message, focus) => {
    await reload({ focus });
    say("teams-status", message);
  });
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
  document.title = `${course.code} · ${course.title} · nxtlab`;
  $("course-role").textContent = `You are ${role === "assistant" ? "an assistant" : `${role === "instructor" ? "an instructor" : "a student"}`} of this course.`;
  $("students-card").hidden = role === "student";
  $("import-card").hidden = role !== "instructor";
  if (role === "instructor") setupImport(courseId, reload);
  $("course-links").hidden = role === "student";
  setupStaff(courseId, role);
  setupVideo(courseId, role);
  setupEditing();
  $("reset-copy").addEventListener("click", () =>
    copyText($("reset-password").textContent, $("reset-copied"), $("reset-password")),
  );
  await reload();
}

start();
