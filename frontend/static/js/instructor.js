// The instructor's stations table: re-fetched whenever /ws/stations says "stations.changed",
// and every 5 s as a fallback.

import { api, wsUrl } from "./api.js";

const REFRESH_MS = 5000;
const STATUSES = ["idle", "busy", "faulted", "maintenance"];
const $ = (id) => document.getElementById(id);

let loading = null;
let again = false;

function cell(content, className) {
  const td = document.createElement("td");
  if (className) td.className = className;
  if (content instanceof Node) td.append(content);
  else td.textContent = content;
  return td;
}

function ago(iso) {
  if (!iso) return "never";
  const then = new Date(iso);
  const s = Math.round((Date.now() - then.getTime()) / 1000);
  if (Number.isNaN(s)) return "";
  if (s < 5) return "just now";
  if (s < 120) return `${s} s ago`;
  if (s < 7200) return `${Math.round(s / 60)} min ago`;
  return then.toLocaleString();
}

function summary(list) {
  const counts = {};
  for (const s of list) counts[s.status] = (counts[s.status] || 0) + 1;
  const online = list.length - (counts.offline || 0);
  const parts = STATUSES.filter((k) => counts[k]).map((k) => `${counts[k]} ${k}`);
  let line = `${online} online${parts.length ? `: ${parts.join(", ")}` : ""}`;
  if (counts.offline) line += ` · ${counts.offline} offline`;
  return `${line} (${list.length} stations)`;
}

function baselineText(baseline) {
  if (!baseline) return "not calibrated";
  return `k ${baseline.k.toFixed(2)} · ωn ${baseline.wn_rad_s.toFixed(1)}`;
}

function healthBadge(health) {
  const span = document.createElement("span");
  if (!health || health.ok == null) {
    span.textContent = "–";
    return span;
  }
  span.className = health.ok ? "health-ok" : "health-failed";
  span.textContent = `${health.ok ? "passed" : "failed"} ${ago(health.checked_at)}`;
  span.title = health.detail || "";
  return span;
}

function calibrateButton(station) {
  const button = document.createElement("button");
  button.type = "button";
  button.textContent = "Calibrate";
  button.title = "Run the standard pulse test and store its fit as the baseline";
  button.addEventListener("click", async () => {
    button.disabled = true;
    try {
      const queued = await api(`/api/v1/stations/${station.id}/calibrate`, { method: "POST" });
      button.textContent = `Run #${queued.run_id} queued`;
    } catch (err) {
      button.textContent = "Calibrate";
      button.disabled = false;
      $("stations-error").textContent = `Cannot calibrate ${station.name}: ${err.message}`;
      $("stations-error").hidden = false;
    }
  });
  return button;
}

function render(list) {
  const rows = list.map((s) => {
    const tr = document.createElement("tr");
    tr.dataset.stationId = String(s.id);
    tr.dataset.status = s.status;
    const badge = document.createElement("span");
    badge.className = `status status-${s.status}`;
    badge.textContent = s.status;
    if (s.fault_reason) badge.title = s.fault_reason;
    const lastSeen = document.createElement("time");
    if (s.last_seen_at) {
      lastSeen.dateTime = s.last_seen_at;
      lastSeen.title = new Date(s.last_seen_at).toLocaleString();
    }
    lastSeen.textContent = ago(s.last_seen_at);
    tr.append(
      cell(s.name, "name"),
      cell(s.kind === "sim" ? "simulated" : `${s.kind}${s.simulated ? " (simulated)" : ""}`),
      cell(badge),
      cell(s.battery_mv == null ? "–" : String(s.battery_mv), "num"),
      cell(s.current_run_id == null ? "–" : `#${s.current_run_id}`),
      cell(lastSeen),
      cell(baselineText(s.baseline)),
      cell(healthBadge(s.health)),
      cell(calibrateButton(s)),
    );
    return tr;
  });
  $("stations").tBodies[0].replaceChildren(...rows);
  $("station-summary").textContent = summary(list);
}

/** Fetch and render; calls that arrive during a fetch coalesce into one more fetch. */
async function refresh() {
  if (loading) {
    again = true;
    return loading;
  }
  loading = (async () => {
    do {
      again = false;
      try {
        render(await api("/api/v1/stations"));
        $("stations-error").hidden = true;
      } catch (err) {
        $("stations-error").textContent = `Cannot load the stations: ${err.message}`;
        $("stations-error").hidden = false;
      }
    } while (again);
  })();
  try {
    await loading;
  } finally {
    loading = null;
  }
}

function setSocketState(state, label) {
  const badge = $("ws-state");
  badge.dataset.state = state;
  badge.textContent = label;
}

function listen(retryMs = 1000) {
  const ws = new WebSocket(wsUrl("/ws/stations"));
  ws.onopen = () => {
    retryMs = 1000;
    setSocketState("live", "live");
    refresh();
  };
  ws.onmessage = (event) => {
    if (typeof event.data !== "string") return;
    try {
      if (JSON.parse(event.data).type === "stations.changed") refresh();
    } catch {
      /* not for us */
    }
  };
  ws.onclose = () => {
    setSocketState("down", "reconnecting…");
    setTimeout(() => listen(Math.min(retryMs * 2, 30000)), retryMs);
  };
}

refresh();
listen();
setInterval(refresh, REFRESH_MS);
