// The staff card of a course's page: its instructors and assistants, for everyone in the course;
// adding one by username (with a role) and removing one for its staff. The API decides who may:
// an assistant trying is shown the API's 403 message.

import { api } from "./api.js";
import { clearErrors, showError } from "./form-errors.js";
import { button, cell } from "./people-ui.js";

const $ = (id) => document.getElementById(id);
const ROLES = { instructor: "Instructor", assistant: "Assistant" };

function say(id, text) {
  $(id).textContent = text;
  $(id).hidden = !text;
}

/** Show and manage the staff of course `courseId`; `role` is the caller's part in it. */
export async function setupStaff(courseId, role) {
  const base = `/api/v1/courses/${courseId}/staff`;
  const form = $("staff-form");
  const canTry = role !== "student";

  function draw(staff) {
    $("staff").tBodies[0].replaceChildren(...staff.map((s) => {
      const tr = document.createElement("tr");
      tr.dataset.username = s.username;
      const actions = document.createElement("div");
      actions.className = "row-actions";
      if (canTry) actions.append(button("Remove", () => remove(s)));
      tr.append(cell(s.username, "name"), cell(s.display_name), cell(ROLES[s.role] || s.role), cell(actions));
      return tr;
    }));
  }

  async function remove(s) {
    if (!window.confirm(`Take ${s.username} off the staff of this course?`)) return;
    say("staff-error", "");
    say("staff-status", "");
    try {
      draw(await api(`${base}/${s.user_id}`, { method: "DELETE" }));
      say("staff-status", `${s.username} is no longer on the staff.`);
    } catch (err) {
      say("staff-error", `Cannot remove ${s.username}: ${err.message}`);
    }
  }

  form.hidden = !canTry;
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors(form, $("staff-error"));
    say("staff-status", "");
    const username = $("staff-username").value.trim();
    try {
      draw(await api(base, { method: "PUT", json: { username, role: $("staff-role").value } }));
      say("staff-status", `${username} is now ${$("staff-role").value === "instructor" ? "an instructor" : "an assistant"} of this course.`);
      $("staff-username").value = "";
    } catch (err) {
      showError(form, $("staff-error"), err);
    }
  });
  try {
    draw(await api(base));
  } catch (err) {
    say("staff-error", `Cannot load the staff: ${err.message}`);
  }
}
