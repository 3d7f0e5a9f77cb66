// The worksheet page for the course's staff, who are in no team: instead of "your team's"
// worksheet they pick one of the teams' (read-only: only a team's members write its answers).
// The choice is in the address (?worksheet=ID), so a reload or a shared link keeps it.

import { api } from "./api.js";
import { el, teamTitle } from "./worksheet-fields.js";

const STAFF_ROLES = new Set(["instructor", "assistant"]);

/** The courses the caller is staff of, by id (empty for a student). */
export async function staffCourses() {
  const courses = await api("/api/v1/courses");
  return new Map(courses.filter((c) => STAFF_ROLES.has(c.my_role)).map((c) => [c.id, c]));
}

/** Fill the team picker with the lab's worksheets of the staff's courses; `current`: shown. */
export async function showTeamPicker(lab, courses, current) {
  const box = document.getElementById("staff-pick");
  const picker = document.getElementById("ws-team-pick");
  const list = (await api(`/api/v1/worksheets?lab=${lab}`)).filter((w) => courses.has(w.course_id));
  const name = (w) => `${courses.get(w.course_id).code} · ${teamTitle(w.team_name)} (${w.status})`;
  picker.replaceChildren(
    el("option", { value: "", text: list.length ? "Choose a team…" : "No team has opened it yet" }),
    ...list.map((w) => el("option", { value: w.id, text: name(w) })));
  picker.value = current ? String(current) : "";
  picker.addEventListener("change", () => {
    if (picker.value) location.search = `?worksheet=${picker.value}`;
  });
  box.hidden = false;
  return list.length;
}
