// A course's calendar page: the term planner (calendar-planner.js), the week of sessions
// (calendar-week.js), the session editor (calendar-session.js) and its stations
// (calendar-assign.js). Its instructors change everything; its assistants read.

import { api } from "./api.js";
import { createAssignments } from "./calendar-assign.js";
import { setupPlanner } from "./calendar-planner.js";
import { createEditor } from "./calendar-session.js";
import { mondayOf, timeZone } from "./calendar-time.js";
import { createWeek } from "./calendar-week.js";

const $ = (id) => document.getElementById(id);
const courseId = Number($("calendar").dataset.courseId);
const base = `/api/v1/courses/${courseId}`;

function fail(text) {
  $("calendar-error").textContent = text;
  $("calendar-error").hidden = false;
}

async function load() {
  const course = await api(base);
  const [groups, teams, stations] = await Promise.all([api(`${base}/groups`), api(`${base}/teams`), api("/api/v1/stations")]);
  return { course, groups, teams, stations };
}

async function start() {
  let data;
  try {
    data = await load();
  } catch (err) {
    fail(err.status === 404 ? "There is no such course, or you have no part in it." : `Cannot load the course: ${err.message}`);
    return;
  }
  const { course, groups, teams, stations } = data;
  const canEdit = course.my_role === "instructor";
  $("calendar-title").textContent = `${course.code} · Calendar`;
  document.title = `${course.code} calendar · nxtlab`;
  $("time-zone").textContent = timeZone();
  $("calendar-readonly").hidden = canEdit;

  const week = createWeek({ courseId, onOpen: (s) => editor.open(s) });
  const assign = createAssignments({ teams, stations, canEdit, onChanged: () => week.refresh() });
  const editor = createEditor({
    courseId,
    groups,
    canEdit,
    onSaved: (s) => week.show(new Date(s.starts_at)),
    onDeleted: () => week.refresh(),
    onShown: (s) => {
      week.select(s ? s.id : null);
      assign.show(s);
    },
  });
  if (canEdit) {
    $("planner-card").hidden = false;
    $("session-new").hidden = false;
    $("session-new").addEventListener("click", () => {
      const today = new Date();
      editor.open(null, mondayOf(today).getTime() === week.monday().getTime() ? today : week.monday());
    });
    setupPlanner({ courseId, groups, teams, stations, onImported: (first) => week.show(first) });
  }
  await week.show(new Date());
}

start();
