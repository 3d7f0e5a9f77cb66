// The calendar page's week view: the course's lab sessions from Monday to Sunday, in the
// browser's time zone, with previous / today / next. Each session is a button that opens it in
// the editor (calendar-session.js).

import { api } from "./api.js";
import { addDays, dayLabel, hhmm, isoDay, mondayOf } from "./calendar-time.js";

const $ = (id) => document.getElementById(id);

function sessionButton(s, openId, onOpen) {
  const b = document.createElement("button");
  b.type = "button";
  b.className = "cal-session";
  b.dataset.sessionId = String(s.id);
  b.dataset.group = s.group_name;
  b.dataset.lab = String(s.lab);
  if (s.id === openId) b.setAttribute("aria-current", "true");
  const start = new Date(s.starts_at);
  const end = new Date(s.ends_at);
  const when = document.createElement("strong");
  when.textContent = `${hhmm(start)}–${hhmm(end)}`;
  const what = document.createElement("span");
  what.textContent = `Lab ${s.lab} · Group ${s.group_name}`;
  const where = document.createElement("span");
  where.className = "cal-stations";
  const n = s.assignments.length;
  where.textContent = n ? `${n} station${n === 1 ? "" : "s"} assigned` : "no stations yet";
  b.append(when, what, where);
  if (s.title && s.title !== `Lab ${s.lab}`) {
    const title = document.createElement("span");
    title.className = "cal-title";
    title.textContent = s.title;
    b.append(title);
  }
  b.addEventListener("click", () => onOpen(s));
  return b;
}

function dayColumn(day, sessions, openId, onOpen) {
  const section = document.createElement("section");
  section.className = "cal-day";
  section.dataset.day = isoDay(day);
  if (isoDay(day) === isoDay(new Date())) section.classList.add("cal-today");
  const head = document.createElement("h3");
  head.textContent = dayLabel(day);
  const list = document.createElement("ul");
  for (const s of sessions) {
    const li = document.createElement("li");
    li.append(sessionButton(s, openId, onOpen));
    list.append(li);
  }
  section.append(head, sessions.length ? list : Object.assign(document.createElement("p"), { className: "hint", textContent: "No session" }));
  if (!sessions.length) section.classList.add("cal-empty");
  return section;
}

/** The week view of course `courseId`; `onOpen(session)` when a session is picked. */
export function createWeek({ courseId, onOpen }) {
  let monday = mondayOf(new Date());
  let openId = null;
  let token = 0;

  async function draw() {
    const mine = ++token;
    const sunday = addDays(monday, 6);
    const to = addDays(monday, 7);
    $("week-title").textContent = `Week of ${dayLabel(monday)} – ${dayLabel(sunday, { year: true })}`;
    const query = new URLSearchParams({ course_id: String(courseId), from: monday.toISOString(), to: to.toISOString() });
    let sessions;
    try {
      sessions = await api(`/api/v1/sessions?${query}`);
    } catch (err) {
      $("week-error").textContent = `Cannot load the sessions: ${err.message}`;
      $("week-error").hidden = false;
      return;
    }
    if (mine !== token) return; // a later week was asked for meanwhile
    $("week-error").hidden = true;
    const days = [...Array(7).keys()].map((i) => addDays(monday, i));
    $("week").replaceChildren(...days.map((day) =>
      dayColumn(day, sessions.filter((s) => isoDay(new Date(s.starts_at)) === isoDay(day)), openId, onOpen),
    ));
    $("week").dataset.monday = isoDay(monday);
  }

  $("week-prev").addEventListener("click", () => show(addDays(monday, -7)));
  $("week-next").addEventListener("click", () => show(addDays(monday, 7)));
  $("week-today").addEventListener("click", () => show(new Date()));

  /** Show the week holding `date` (the same week again: reload it). */
  function show(date) {
    monday = mondayOf(date);
    return draw();
  }

  return {
    show,
    refresh: draw,
    /** Mark session `id` as the one open in the editor (null: none). */
    select(id) {
      openId = id;
      for (const b of $("week").querySelectorAll(".cal-session")) {
        if (Number(b.dataset.sessionId) === id) b.setAttribute("aria-current", "true");
        else b.removeAttribute("aria-current");
      }
    },
    /** The Monday of the week shown. */
    monday: () => monday,
  };
}
