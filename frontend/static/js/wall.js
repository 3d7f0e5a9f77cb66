// The lab wall: one /ws/lab socket (format in app/realtime/wall.py) drives every tile. Messages
// only update the tiles' state and buffers; one animation loop redraws dirty plots at most
// 10 times a second and refreshes the time left twice a second. Reconnects by itself.

import { wsUrl } from "./api.js";
import { watchCameras } from "./wall-camera.js";
import { Tile } from "./wall-tile.js";

const DRAW_MS = 100;
const CLOCK_MS = 500;
const CLOSE_POLICY = 1008;
const $ = (id) => document.getElementById(id);

const tiles = new Map(); // station id → Tile
let offsetMs = 0; // server clock − this browser's clock
const clock = () => Date.now() + offsetMs;

function setSocketState(state, label) {
  const badge = $("ws-state");
  badge.dataset.state = state;
  badge.textContent = label;
}

function header(snapshot) {
  const { queue, progress } = snapshot;
  const anywhere = queue.any_station ? ` (${queue.any_station} for any station)` : "";
  $("wall-queue").textContent = `Queue: ${queue.total} waiting${anywhere}`;
  $("wall-queue").dataset.total = String(queue.total);
  const p = progress;
  const teams = `${p.teams_started} team${p.teams_started === 1 ? "" : "s"}`;
  $("wall-progress").textContent =
    `${p.title}: ${p.runs_completed} completed · ${p.runs_failed} failed or interrupted · ` +
    `${p.runs_active} active · ${p.runs_queued} queued · ${teams} ran something`;
  const on = p.sessions || [];
  $("wall-progress").hidden = on.length > 0;
  $("wall-sessions").hidden = on.length === 0;
  $("wall-sessions").replaceChildren(...on.map(sessionLine));
}

const hhmm = (iso) =>
  new Date(iso).toLocaleTimeString([], { hour: "2-digit", minute: "2-digit" });

// One session on now: what, until when, and its teams (station, ran ▶, handed in ✓).
function sessionLine(s) {
  const line = document.createElement("p");
  line.className = "wall-session";
  line.dataset.sessionId = String(s.id);
  const n = s.teams.length;
  const what = document.createElement("strong");
  what.textContent = `${s.course} ${s.group} · lab ${s.lab}`;
  const facts = document.createElement("span");
  facts.className = "wall-session-facts";
  facts.textContent =
    ` ${hhmm(s.starts_at)}–${hhmm(s.ends_at)} · ${s.minutes_left} min left · ` +
    `ran ${s.teams_ran}/${n} · handed in ${s.teams_submitted}/${n} · ${s.queued} queued`;
  line.append(what, facts);
  for (const team of s.teams) {
    const chip = document.createElement("span");
    chip.className = "wall-team";
    chip.dataset.ran = String(team.ran);
    chip.dataset.submitted = String(team.submitted);
    const marks = `${team.ran ? " ▶" : ""}${team.submitted ? " ✓" : ""}`;
    chip.textContent = `${team.name}@${team.station}${marks}`;
    chip.title =
      `${team.ran ? "has run" : "no run yet"}, ` +
      `${team.submitted ? "worksheet handed in" : "worksheet not handed in"}`;
    line.append(" ", chip);
  }
  return line;
}

function stations(snapshot, receivedAt) {
  offsetMs = Date.parse(snapshot.server_time) - receivedAt;
  header(snapshot);
  const seen = new Set();
  const container = $("tiles");
  let previous = null;
  for (const station of snapshot.stations) {
    seen.add(station.id);
    let tile = tiles.get(station.id);
    const fresh = !tile;
    if (fresh) {
      tile = new Tile(station);
      tiles.set(station.id, tile);
    }
    const at = previous ? previous.nextSibling : container.firstChild;
    if (tile.root !== at) container.insertBefore(tile.root, at);
    if (fresh) tile.mount();
    tile.update(station, clock);
    previous = tile.root;
  }
  for (const [id, tile] of tiles) {
    if (!seen.has(id)) {
      tile.destroy();
      tiles.delete(id);
    }
  }
}

function samples(message) {
  for (const run of message.runs) {
    const tile = tiles.get(run.station_id);
    if (tile) tile.append(run.run_id, run.t, run.y, run.r);
  }
}

function listen(retryMs = 1000) {
  const ws = new WebSocket(wsUrl("/ws/lab"));
  ws.onopen = () => {
    retryMs = 1000;
    setSocketState("live", "live");
  };
  ws.onmessage = (event) => {
    if (typeof event.data !== "string") return;
    const message = JSON.parse(event.data);
    if (message.type === "stations") stations(message, Date.now());
    else if (message.type === "samples") samples(message);
  };
  ws.onclose = (event) => {
    if (event.code === CLOSE_POLICY) {
      setSocketState("down", event.reason || "not allowed");
      return;
    }
    setSocketState("down", "reconnecting…");
    setTimeout(() => listen(Math.min(retryMs * 2, 10000)), retryMs);
  };
}

let lastDraw = 0;
let lastClock = 0;
function loop(now) {
  requestAnimationFrame(loop);
  if (now - lastDraw >= DRAW_MS) {
    lastDraw = now;
    for (const tile of tiles.values()) tile.draw();
  }
  if (now - lastClock >= CLOCK_MS) {
    lastClock = now;
    for (const tile of tiles.values()) tile.tick(clock);
  }
}

const resizer = new ResizeObserver(() => {
  for (const tile of tiles.values()) tile.fit();
});
resizer.observe($("tiles"));
listen();
watchCameras(tiles);
requestAnimationFrame(loop);
