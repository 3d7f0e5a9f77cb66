// One row of the instructor's stations table, updated in place on every push (so that a
// focused button or a note beside the station survives the next change).

import { StationActions } from "./station-actions.js";

export function ago(iso) {
  if (!iso) return "never";
  const then = new Date(iso);
  const s = Math.round((Date.now() - then.getTime()) / 1000);
  if (Number.isNaN(s)) return "";
  if (s < 5) return "just now";
  if (s < 120) return `${s} s ago`;
  if (s < 7200) return `${Math.round(s / 60)} min ago`;
  return then.toLocaleString();
}

function baselineText(baseline) {
  if (!baseline) return "not calibrated";
  return `k ${baseline.k.toFixed(2)} · ωn ${baseline.wn_rad_s.toFixed(1)}`;
}

function kindText(s) {
  return s.kind === "sim" ? "simulated" : `${s.kind}${s.simulated ? " (simulated)" : ""}`;
}

const COLUMNS = [
  ["name", "Name"],
  ["status", "Status"],
  ["battery", "Battery [mV]"],
  ["run", "Current run"],
  ["seen", "Last seen"],
  ["baseline", "Baseline"],
  ["health", "Health check"],
  ["actions", "Actions"],
];

export class StationRow {
  constructor(station, { onChanged }) {
    this.tr = document.createElement("tr");
    this.tr.dataset.stationId = String(station.id);
    this.tr.dataset.name = station.name;
    this.cells = {};
    for (const [name, label] of COLUMNS) {
      const td = document.createElement(name === "name" ? "th" : "td");
      if (name === "name") td.scope = "row";
      td.className = `col-${name}`;
      td.dataset.label = label; // the heading shown beside the value on a narrow screen
      this.cells[name] = td;
      this.tr.append(td);
    }
    this.cells.battery.classList.add("num");
    const named = document.createElement("span");
    this.name = document.createElement("span");
    this.kind = document.createElement("span");
    this.kind.className = "station-kind";
    named.append(this.name, this.kind);
    this.cells.name.append(named);
    const state = document.createElement("span");
    this.badge = document.createElement("span");
    this.reason = document.createElement("span");
    this.reason.className = "status-reason";
    state.append(this.badge, this.reason);
    this.cells.status.append(state);
    this.seen = document.createElement("time");
    this.cells.seen.append(this.seen);
    this.health = document.createElement("span");
    this.cells.health.append(this.health);
    this.actions = new StationActions(station, { onChanged });
    this.cells.actions.append(this.actions.root);
    this.update(station);
  }

  update(s) {
    this.station = s;
    this.tr.dataset.status = s.status;
    this.name.textContent = s.name;
    this.kind.textContent = kindText(s);
    this.badge.className = `status status-${s.status}`;
    this.badge.textContent = s.status;
    this.reason.textContent = s.status_reason ? ` ${s.status_reason}` : "";
    this.cells.battery.textContent = s.battery_mv == null ? "–" : String(s.battery_mv);
    this.cells.run.textContent = s.current_run_id == null ? "–" : `#${s.current_run_id}`;
    this.cells.baseline.textContent = baselineText(s.baseline);
    // nothing to say: left out of a narrow screen's card
    this.cells.battery.dataset.empty = String(s.battery_mv == null);
    this.cells.run.dataset.empty = String(s.current_run_id == null);
    this.cells.seen.dataset.empty = String(s.status !== "offline");
    this.cells.health.dataset.empty = String(!s.health || s.health.ok == null);
    this.tick();
    this.actions.update(s);
  }

  /** The relative times ("12 s ago"), recomputed without asking the server. */
  tick() {
    const s = this.station;
    if (s.last_seen_at) {
      this.seen.dateTime = s.last_seen_at;
      this.seen.title = new Date(s.last_seen_at).toLocaleString();
    }
    this.seen.textContent = s.status === "offline" ? ago(s.last_seen_at) : "online";
    const health = s.health;
    if (!health || health.ok == null) {
      this.health.className = "";
      this.health.textContent = "–";
      this.health.title = "";
      return;
    }
    this.health.className = health.ok ? "health-ok" : "health-failed";
    this.health.textContent = `${health.ok ? "passed" : "failed"} ${ago(health.checked_at)}`;
    this.health.title = health.detail || "";
  }
}
