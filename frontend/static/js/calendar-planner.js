// The calendar page's term planner: a form prefilled from the course (groups and their teams, the
// lab's stations, one weekly window, the three labs), POST /api/v1/planner, the plan as figures
// and a timetable, and "Import into the calendar" (POST /api/v1/sessions/import) in one click.
// A 422 names the field (groups.1.teams, windows.0.length_min): it is shown beside it.

import { ApiError, api } from "./api.js";
import { clearErrors, showError } from "./form-errors.js";
import { WEEKDAYS, addDays, dayLabel, isoDay, mondayOf, timeZone, wallClock } from "./calendar-time.js";

const $ = (id) => document.getElementById(id);
const LABS = [
  { number: 1, title: "Modelling" },
  { number: 2, title: "PID control" },
  { number: 3, title: "State space" },
];
const PAPER_WINDOW = { weekday: 1, start: "14:00", length_min: 180 };

function field(id, labelHtml, input, errorId) {
  const wrap = document.createElement("div");
  wrap.className = "field";
  const label = document.createElement("label");
  label.htmlFor = id;
  label.innerHTML = labelHtml;
  input.id = id;
  const error = document.createElement("p");
  error.className = "field-error";
  error.id = `${errorId}-error`;
  error.hidden = true;
  wrap.append(label, input, error);
  return wrap;
}

function input(type, name, value, extra = {}) {
  const el = document.createElement("input");
  el.type = type;
  el.dataset.field = name;
  el.value = value ?? "";
  Object.assign(el, extra);
  return el;
}

function rowError(name) {
  const p = document.createElement("p");
  p.className = "field-error plan-row-error";
  p.id = `${name}-error`;
  p.hidden = true;
  return p;
}

function removeButton(label, onClick) {
  const b = document.createElement("button");
  b.type = "button";
  b.className = "plan-remove";
  b.textContent = "Remove";
  b.setAttribute("aria-label", label);
  b.addEventListener("click", onClick);
  return b;
}

const hidden = (text) => `<span class="visually-hidden">${text} </span>`;

/** The form's rows, read back from their inputs (so a removal keeps what was typed). */
function readRows(box, names) {
  return [...box.querySelectorAll(".plan-row")].map((row) =>
    Object.fromEntries(names.map((n) => [n, row.querySelector(`[data-name="${n}"]`).value])),
  );
}

function drawGroups(groups) {
  $("plan-groups").replaceChildren(...groups.map((g, i) => {
    const row = document.createElement("div");
    row.className = "plan-row";
    const name = input("text", `groups.${i}.name`, g.name, { maxLength: 32, autocomplete: "off" });
    const teams = input("number", `groups.${i}.teams`, g.teams, { min: 1, max: 500 });
    name.dataset.name = "name";
    teams.dataset.name = "teams";
    row.append(
      field(`plan-group-${i}-name`, `${hidden(`Group ${i + 1}`)}Name`, name, `groups.${i}.name`),
      field(`plan-group-${i}-teams`, `${hidden(`Group ${i + 1}`)}Teams`, teams, `groups.${i}.teams`),
      removeButton(`Remove group ${i + 1}`, () => drawGroups(readRows($("plan-groups"), ["name", "teams"]).filter((_, k) => k !== i))),
      rowError(`groups.${i}`),
    );
    return row;
  }));
}

function daySelect(name, value) {
  const select = document.createElement("select");
  select.dataset.field = name;
  select.dataset.name = "weekday";
  WEEKDAYS.forEach((day, index) => select.append(new Option(day, String(index), false, index === Number(value))));
  return select;
}

function drawWindows(windows) {
  $("plan-windows").replaceChildren(...windows.map((w, i) => {
    const row = document.createElement("div");
    row.className = "plan-row";
    const start = input("time", `windows.${i}.start`, w.start);
    const length = input("number", `windows.${i}.length_min`, w.length_min, { min: 1, max: 1440 });
    start.dataset.name = "start";
    length.dataset.name = "length_min";
    const label = hidden(`Window ${i + 1}`);
    row.append(
      field(`plan-window-${i}-day`, `${label}Day`, daySelect(`windows.${i}.weekday`, w.weekday), `windows.${i}.weekday`),
      field(`plan-window-${i}-start`, `${label}Starts`, start, `windows.${i}.start`),
      field(`plan-window-${i}-length`, `${label}Minutes`, length, `windows.${i}.length_min`),
      removeButton(`Remove window ${i + 1}`, () =>
        drawWindows(readRows($("plan-windows"), ["weekday", "start", "length_min"]).filter((_, k) => k !== i)),
      ),
      rowError(`windows.${i}`),
    );
    return row;
  }));
}

function drawLabs() {
  $("plan-labs").replaceChildren(...LABS.map((lab) => {
    const row = document.createElement("div");
    row.className = "plan-row";
    row.dataset.lab = String(lab.number);
    const take = document.createElement("label");
    take.className = "choice plan-lab-choice";
    const box = input("checkbox", "", "", { checked: true, id: `plan-lab-${lab.number}` });
    delete box.dataset.field;
    take.append(box, ` Lab ${lab.number} · ${lab.title}`);
    const length = input("number", "", 90, { min: 1, max: 1440 });
    delete length.dataset.field;
    row.append(take, field(`plan-lab-${lab.number}-length`, `${hidden(`Lab ${lab.number}`)}Minutes`, length, `lab${lab.number}`));
    return row;
  }));
}

/** The request body from the form; each included lab's inputs get the field name they will be
 * refused under (labs.k.… is the k-th lab sent). */
function body() {
  const number = (el) => (el.value === "" ? null : Number(el.value));
  const labs = [];
  for (const row of $("plan-labs").querySelectorAll(".plan-row")) {
    const length = row.querySelector('input[type="number"]');
    length.parentElement.querySelector(".field-error").id = `lab${row.dataset.lab}-error`;
    delete length.dataset.field;
    if (!row.querySelector('input[type="checkbox"]').checked) continue;
    const k = labs.length;
    length.dataset.field = `labs.${k}.duration_min`;
    length.parentElement.querySelector(".field-error").id = `labs.${k}.duration_min-error`;
    labs.push({ number: Number(row.dataset.lab), duration_min: number(length) });
  }
  return {
    term_start: $("plan-term-start").value || null,
    stations: number($("plan-stations")),
    max_weeks: number($("plan-max-weeks")),
    groups: readRows($("plan-groups"), ["name", "teams"]).map((g) => ({ name: g.name.trim(), teams: g.teams === "" ? null : Number(g.teams) })),
    windows: readRows($("plan-windows"), ["weekday", "start", "length_min"]).map((w) => ({
      weekday: Number(w.weekday),
      start: w.start || null,
      length_min: w.length_min === "" ? null : Number(w.length_min),
    })),
    labs,
    rules: { allow_two_labs_per_week: $("plan-two-a-week").checked, labs_in_order: $("plan-in-order").checked },
  };
}

/** "overlaps windows.0 (…)" as the form numbers them: "overlaps window 1 (…)". */
const words = (msg) => msg.replace(/\b(window|group|lab)s\.(\d+)\b/g, (_, what, i) => `${what} ${Number(i) + 1}`);

/** Field errors that name a row or a list (windows.1, groups) go to its slot; the rest as usual. */
function showPlanError(form, box, err) {
  if (!(err instanceof ApiError) || !err.fields.length) return showError(form, box, err);
  const fields = err.fields.map((f) => ({ ...f, msg: words(f.msg) }));
  const rest = fields.filter(({ field, msg }) => {
    const slot = field && !form.querySelector(`[data-field="${field}"]`) ? document.getElementById(`${field}-error`) : null;
    if (!slot) return true;
    slot.textContent = msg;
    slot.hidden = false;
    return false;
  });
  if (rest.length) return showError(form, box, new ApiError(err.status, err.message, rest));
  box.textContent = "Please correct the marked fields.";
  box.hidden = false;
}

function teamsText(s) {
  const span = (list) => (list.length > 1 ? `${list[0]}–${list.at(-1)}` : `${list[0]}`);
  return `${s.teams.length} teams (${span(s.teams)}) at stations ${span(s.stations)}`;
}

function timetableRows(sessions) {
  let week = null;
  return sessions.map((s) => {
    const tr = document.createElement("tr");
    const start = wallClock(s.start);
    const cells = [dayLabel(start.day, { year: true }), `${start.time}–${wallClock(s.end).time}`, `Lab ${s.lab}`, s.who, teamsText(s)];
    if (s.week !== week) {
      week = s.week;
      const th = document.createElement("th");
      th.scope = "rowgroup";
      th.rowSpan = sessions.filter((o) => o.week === s.week).length;
      th.textContent = `Week ${s.week}`;
      tr.className = "week-start";
      tr.append(th);
    }
    for (const text of cells) {
      const td = document.createElement("td");
      td.textContent = text;
      tr.append(td);
    }
    return tr;
  });
}

function optionRows(options) {
  return options.map((o) => {
    const tr = document.createElement("tr");
    const values = [o.windows.join(" + "), o.weeks ?? "–", o.instructor_h ?? "–", o.fits_term ? o.note : `${o.note} (longer than the term)`];
    values.forEach((v, i) => {
      const td = document.createElement("td");
      td.textContent = String(v);
      if (i === 1 || i === 2) td.className = "num";
      tr.append(td);
    });
    return tr;
  });
}

function showPlan(plan) {
  const plural = (n, word) => `${n} ${word}${n === 1 ? "" : "s"}`;
  $("plan-hours").textContent = `${plan.instructor_h} h`;
  $("plan-weeks").textContent = plural(plan.weeks, "week");
  const shortest = plan.weeks === plan.lower_bound_weeks;
  $("plan-bound").textContent = plural(plan.lower_bound_weeks, "week");
  $("plan-shortest").textContent = shortest ? "as short as possible" : `${plan.weeks - plan.lower_bound_weeks} more than the bound`;
  $("plan-count").textContent = String(plan.sessions.length);
  $("plan-explanation").replaceChildren(...plan.explanation.map((line) => Object.assign(document.createElement("li"), { textContent: line })));
  $("plan-options-wrap").hidden = plan.options.length < 2;
  $("plan-options").tBodies[0].replaceChildren(...optionRows(plan.options));
  $("plan-timetable").tBodies[0].replaceChildren(...timetableRows(plan.sessions));
  $("plan-result").hidden = false;
}

/** Set up the planner card of course `courseId`; `onImported(firstStart)` after an import. */
export function setupPlanner({ courseId, groups, teams, stations, onImported }) {
  const form = $("planner-form");
  let plan = null;
  const counts = groups
    .map((g) => ({ name: g.name, teams: teams.filter((t) => t.group_id === g.id).length }))
    .filter((g) => g.teams > 0);
  $("plan-term-start").value = isoDay(addDays(mondayOf(new Date()), 7));
  $("plan-stations").value = String(stations.length || 1);
  $("plan-max-weeks").value = "14";
  drawGroups(counts.length ? counts : [{ name: "", teams: "" }]);
  drawWindows([PAPER_WINDOW]);
  drawLabs();
  $("plan-add-group").addEventListener("click", () => drawGroups([...readRows($("plan-groups"), ["name", "teams"]), { name: "", teams: "" }]));
  $("plan-add-window").addEventListener("click", () =>
    drawWindows([...readRows($("plan-windows"), ["weekday", "start", "length_min"]), { ...PAPER_WINDOW, weekday: 3 }]),
  );
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors(form, $("planner-error"));
    $("import-error").hidden = $("import-status").hidden = true;
    $("plan-run").disabled = true;
    try {
      plan = await api("/api/v1/planner", { method: "POST", json: body() });
      showPlan(plan);
      $("plan-import").disabled = false;
    } catch (err) {
      plan = null;
      $("plan-result").hidden = true;
      showPlanError(form, $("planner-error"), err);
    } finally {
      $("plan-run").disabled = false;
    }
  });
  $("plan-import").addEventListener("click", async () => {
    if (!plan) return;
    $("import-error").hidden = $("import-status").hidden = true;
    $("plan-import").disabled = true;
    try {
      const made = await api("/api/v1/sessions/import", {
        method: "POST",
        json: { course_id: courseId, timezone: timeZone(), sessions: plan.sessions },
      });
      const first = new Date(made[0].starts_at);
      const last = new Date(made.at(-1).starts_at);
      $("import-status").textContent = `Imported ${made.length} sessions with their stations, ${dayLabel(first, { year: true })} to ${dayLabel(last, { year: true })}.`;
      $("import-status").hidden = false;
      onImported(first);
      $("week-card").scrollIntoView({ block: "start" });
    } catch (err) {
      $("import-error").textContent = `Not imported (nothing was stored): ${err.message}`;
      $("import-error").hidden = false;
      $("plan-import").disabled = false;
    }
  });
}
