// The calendar page's station assignments of one session: each team of its group with a station
// picker (a change is saved at once with PUT …/assignments), and "Auto-assign stations"
// (POST …/assignments/auto: a team nobody is in gets no station). A refused change is undone
// and the API's reason shown beside it.

import { api } from "./api.js";

const $ = (id) => document.getElementById(id);

function say(id, text) {
  $(id).textContent = text;
  $(id).hidden = !text;
}

function stationLabel(station) {
  const out = station.status === "maintenance" || station.status === "faulted" || station.status === "offline";
  return out ? `${station.name} (${station.status})` : station.name;
}

/** The assignments panel; `onChanged(session)` after a change, with the session as it is now. */
export function createAssignments({ teams, stations, canEdit, onChanged }) {
  const byName = [...stations].sort((a, b) => a.name.localeCompare(b.name));
  let session = null;
  let rows = [];

  function picker(team, stationId) {
    const select = document.createElement("select");
    select.id = `assign-team-${team.id}`;
    select.dataset.teamId = String(team.id);
    select.setAttribute("aria-describedby", `assign-team-${team.id}-error`);
    select.disabled = !canEdit;
    select.append(new Option("— no station —", ""));
    for (const s of byName) select.append(new Option(stationLabel(s), String(s.id), false, s.id === stationId));
    select.addEventListener("change", () => change(team));
    return select;
  }

  function item(team, stationId) {
    const li = document.createElement("li");
    li.dataset.team = team.name;
    const label = document.createElement("label");
    label.htmlFor = `assign-team-${team.id}`;
    label.innerHTML = '<span class="visually-hidden">Station of </span>';
    label.append(team.name);
    const error = document.createElement("p");
    error.className = "field-error";
    error.id = `assign-team-${team.id}-error`;
    error.hidden = true;
    li.append(label, picker(team, stationId), error);
    return li;
  }

  function draw() {
    const mine = teams.filter((t) => t.group_id === session.group_id);
    const at = new Map(rows.map((r) => [r.team_id, r.station_id]));
    $("assignments").replaceChildren(...mine.map((team) => item(team, at.get(team.id) ?? null)));
    $("assign-count").textContent = `${rows.length} of ${mine.length} teams at a station`;
  }

  async function change(team) {
    say("assign-error", "");
    say("assign-status", "");
    const wanted = [...$("assignments").querySelectorAll("select")]
      .filter((s) => s.value)
      .map((s) => ({ team_id: Number(s.dataset.teamId), station_id: Number(s.value) }));
    try {
      rows = await api(`/api/v1/sessions/${session.id}/assignments`, { method: "PUT", json: wanted });
      draw();
      const now = rows.find((r) => r.team_id === team.id);
      say("assign-status", now ? `${team.name} is at ${now.station_name}.` : `${team.name} has no station now.`);
      onChanged({ ...session, assignments: rows });
    } catch (err) {
      draw(); // back to what is stored
      const again = $(`assign-team-${team.id}`);
      const slot = $(`assign-team-${team.id}-error`);
      slot.textContent = `Not changed: ${err.message}`;
      slot.hidden = false;
      again.setAttribute("aria-invalid", "true");
      again.focus();
    }
  }

  async function auto() {
    say("assign-error", "");
    say("assign-status", "");
    try {
      rows = await api(`/api/v1/sessions/${session.id}/assignments/auto`, { method: "POST" });
      draw();
      say("assign-status", autoAssigned(rows));
      onChanged({ ...session, assignments: rows });
    } catch (err) {
      say("assign-error", `Not assigned: ${err.message}`);
    }
  }

  /** What auto-assign did: the teams left without a station are the ones nobody is in. */
  function autoAssigned(made) {
    const at = new Set(made.map((r) => r.team_id));
    const empty = teams.filter((t) => t.group_id === session.group_id && !at.has(t.id)).map((t) => t.name);
    const none = empty.length ? `; no station for ${empty.join(", ")}: nobody is in ${empty.length === 1 ? "it" : "them"}` : "";
    return `Assigned ${made.length} teams to the free stations in service${none}.`;
  }

  $("assign-auto").hidden = !canEdit;
  $("assign-auto").addEventListener("click", auto);

  return {
    /** Show the stations of `next` (null: hide the panel). */
    show(next) {
      session = next;
      $("assign-panel").hidden = !next;
      if (!next) return;
      rows = next.assignments;
      say("assign-error", "");
      say("assign-status", "");
      draw();
    },
  };
}
