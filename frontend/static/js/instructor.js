// The instructor's Stations page: every station with its status, pushed by /ws/stations (no
// poll while the socket is up), and every action on each (station-actions.js).

import { watchStations } from "./stations.js";
import { StationRow } from "./station-row.js";

const STATUSES = ["idle", "busy", "faulted", "maintenance"];
const TICK_MS = 5000;
const $ = (id) => document.getElementById(id);
const rows = new Map(); // station id → StationRow

function summary(list) {
  const counts = {};
  for (const s of list) counts[s.status] = (counts[s.status] || 0) + 1;
  const online = list.length - (counts.offline || 0);
  const parts = STATUSES.filter((k) => counts[k]).map((k) => `${counts[k]} ${k}`);
  let line = `${online} online${parts.length ? `: ${parts.join(", ")}` : ""}`;
  if (counts.offline) line += ` · ${counts.offline} offline`;
  return `${line} (${list.length} stations)`;
}

/** One station as an action returned it, before the push that follows. */
function changed(station) {
  const row = rows.get(station.id);
  if (row) row.update({ ...row.station, ...station });
}

function render(list) {
  const body = $("stations").tBodies[0];
  const seen = new Set();
  let previous = null;
  for (const s of list) {
    seen.add(s.id);
    let row = rows.get(s.id);
    if (row) row.update(s);
    else rows.set(s.id, (row = new StationRow(s, { onChanged: changed })));
    const at = previous ? previous.nextSibling : body.firstChild;
    if (row.tr !== at) body.insertBefore(row.tr, at);
    previous = row.tr;
  }
  for (const [id, row] of rows) {
    if (!seen.has(id)) {
      row.tr.remove();
      rows.delete(id);
    }
  }
  $("station-summary").textContent = summary(list);
}

const LABELS = { live: "live", down: "reconnecting… (checking every 15 s)", refused: "log in again" };

function socketState(state) {
  const badge = $("ws-state");
  badge.dataset.state = state === "live" ? "live" : "down";
  badge.textContent = LABELS[state] || state;
}

watchStations(render, socketState);
setInterval(() => {
  for (const row of rows.values()) row.tick();
}, TICK_MS);
