// The course list, and (lab staff) the form that adds a course.

import { api } from "./api.js";
import { clearErrors, showError } from "./form-errors.js";

const $ = (id) => document.getElementById(id);

async function load() {
  try {
    const courses = await api("/api/v1/courses");
    $("courses").replaceChildren(
      ...courses.map((c) => {
        const li = document.createElement("li");
        const a = document.createElement("a");
        a.href = `/courses/${c.id}`;
        a.textContent = `${c.code} · ${c.title}`;
        const role = document.createElement("span");
        role.className = "badge";
        role.textContent = c.my_role;
        li.append(a, " ", role);
        return li;
      }),
    );
    $("courses-empty").hidden = courses.length > 0;
  } catch (err) {
    $("courses-error").textContent = `Cannot load the courses: ${err.message}`;
    $("courses-error").hidden = false;
  }
}

const form = $("course-form");
if (form) {
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors(form, $("course-form-error"));
    const body = { code: $("course-code").value.trim(), title: $("course-title").value.trim() };
    try {
      const made = await api("/api/v1/courses", { method: "POST", json: body });
      location.assign(`/courses/${made.id}`);
    } catch (err) {
      showError(form, $("course-form-error"), err);
    }
  });
}

load();
