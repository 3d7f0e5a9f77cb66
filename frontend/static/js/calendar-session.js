// The calendar page's session editor: create a session, or change an existing one's lab, day,
// times and title (a move is a change of day or time), or delete it. The API's refusals are
// shown beside the field: a 422 where it names one, a 409 (the group or a station is taken at
// that time) beside the start time.

import { api } from "./api.js";
import { clearErrors, showError } from "./form-errors.js";
import { dayLabel, hhmm, instant, isoDay } from "./calendar-time.js";

const $ = (id) => document.getElementById(id);

function say(id, text) {
  $(id).textContent = text;
  $(id).hidden = !text;
}

function fieldProblem(field, message) {
  const slot = $(`${field}-error`);
  slot.textContent = message;
  slot.hidden = false;
  document.querySelector(`#session-form [data-field="${field}"]`).setAttribute("aria-invalid", "true");
}

/** The times of the form, or null after marking what is missing. */
function times() {
  const day = $("session-day").value;
  const starts = instant(day, $("session-start").value);
  const ends = instant(day, $("session-end").value);
  if (!day) fieldProblem("day", "give the day of the session");
  if (!$("session-start").value) fieldProblem("starts_at", "give the time it starts");
  if (!$("session-end").value) fieldProblem("ends_at", "give the time it ends");
  return starts && ends ? { starts_at: starts.toISOString(), ends_at: ends.toISOString() } : null;
}

/**
 * The editor of course `courseId`'s sessions. `onSaved(session)` after a create or change,
 * `onDeleted()` after a delete, `onShown(session | null)` when it shows one (null: a new one, or
 * the editor closed).
 */
export function createEditor({ courseId, groups, canEdit, onSaved, onDeleted, onShown }) {
  const form = $("session-form");
  let current = null;
  $("session-group").replaceChildren(...groups.map((g) => new Option(`Group ${g.name}`, String(g.id))));
  for (const el of form.querySelectorAll("input, select")) el.disabled = !canEdit;
  $("session-actions").hidden = !canEdit;

  function open(session, day, { focus = true } = {}) {
    current = session;
    clearErrors(form, $("session-error"));
    say("session-status", "");
    const start = session ? new Date(session.starts_at) : null;
    $("session-title").textContent = session
      ? `Lab ${session.lab} · Group ${session.group_name}, ${dayLabel(start, { year: true })}`
      : "New session";
    $("session-group").value = session ? String(session.group_id) : $("session-group").value;
    $("session-group").disabled = !canEdit || Boolean(session);
    $("session-lab").value = String(session ? session.lab : 1);
    $("session-day").value = session ? isoDay(start) : isoDay(day);
    $("session-start").value = session ? hhmm(start) : "14:00";
    $("session-end").value = session ? hhmm(new Date(session.ends_at)) : "15:30";
    $("session-title-input").value = session?.title ?? "";
    $("session-save").textContent = session ? "Save changes" : "Create session";
    $("session-delete").hidden = !session;
    $("session-card").hidden = false;
    onShown(session);
    if (focus) $("session-title").focus();
  }

  async function save(event) {
    event.preventDefault();
    clearErrors(form, $("session-error"));
    say("session-status", "");
    const when = times();
    if (!when) return say("session-error", "Please correct the marked fields.");
    const fields = { lab: Number($("session-lab").value), ...when, title: $("session-title-input").value.trim() || null };
    const creating = !current;
    try {
      const saved = creating
        ? await api("/api/v1/sessions", { method: "POST", json: { course_id: courseId, group_id: Number($("session-group").value), ...fields } })
        : await api(`/api/v1/sessions/${current.id}`, { method: "PATCH", json: fields });
      open(saved, null, { focus: false });
      say("session-status", creating ? "Session created." : "Changes saved.");
      onSaved(saved);
    } catch (err) {
      if (err.status === 409) {
        fieldProblem("starts_at", err.message);
        $("session-day").setAttribute("aria-invalid", "true");
        say("session-error", "Not saved: that time is taken (see beside the start time).");
      } else {
        showError(form, $("session-error"), err);
      }
    }
  }

  async function remove() {
    const label = $("session-title").textContent;
    if (!window.confirm(`Delete the session ${label}? Its station assignments go with it.`)) return;
    try {
      await api(`/api/v1/sessions/${current.id}`, { method: "DELETE" });
      close();
      onDeleted();
    } catch (err) {
      say("session-error", `Not deleted: ${err.message}`);
    }
  }

  function close() {
    const id = current?.id;
    current = null;
    $("session-card").hidden = true;
    onShown(null);
    // Back to where the user was: the session's button in the week, or the week's controls.
    (document.querySelector(`.cal-session[data-session-id="${id}"]`) || $("week-today")).focus();
  }

  form.addEventListener("submit", save);
  $("session-delete").addEventListener("click", remove);
  $("session-close").addEventListener("click", close);
  return { open, close, current: () => current };
}
