// The station picker: "Any idle station" and every station with its status, kept fresh by the
// pushes of /ws/stations (one socket per page, whoever listens); only while that socket is down
// does a slow poll of GET /api/v1/stations stand in.

import { api, wsUrl } from "./api.js";

const FALLBACK_MS = 15000;
const CLOSE_POLICY = 1008;
const listeners = new Set();
const stateListeners = new Set();
let socket = null;
let last = null;
let poll = null;

function deliver(list) {
  last = list;
  for (const listener of listeners) listener(list);
}

function setState(state) {
  for (const listener of stateListeners) listener(state);
}

function fallback(on) {
  if (on && !poll) {
    const once = () => api("/api/v1/stations").then(deliver, () => {});
    once();
    poll = setInterval(once, FALLBACK_MS);
  } else if (!on && poll) {
    clearInterval(poll);
    poll = null;
  }
}

function connect(retryMs = 1000) {
  const ws = new WebSocket(wsUrl("/ws/stations"));
  socket = ws;
  ws.onopen = () => {
    retryMs = 1000;
    fallback(false);
    setState("live");
  };
  ws.onmessage = (event) => {
    if (typeof event.data !== "string") return;
    let message;
    try {
      message = JSON.parse(event.data);
    } catch {
      return;
    }
    if (message.type === "stations.changed" && Array.isArray(message.stations)) deliver(message.stations);
  };
  ws.onclose = (event) => {
    fallback(true);
    setState(event.code === CLOSE_POLICY ? "refused" : "down");
    if (event.code !== CLOSE_POLICY) setTimeout(() => connect(Math.min(retryMs * 2, 30000)), retryMs);
  };
}

/**
 * Call `onList(list)` with every station (as GET /api/v1/stations lists them) now and whenever
 * one changes; `onState("live" | "down" | "refused")` follows the socket. Returns a function
 * that stops listening.
 */
export function watchStations(onList, onState = () => {}) {
  listeners.add(onList);
  stateListeners.add(onState);
  if (last) onList(last);
  if (!socket) connect();
  return () => {
    listeners.delete(onList);
    stateListeners.delete(onState);
  };
}

/** Fetch the stations and refill `select` (keeping the choice); returns a Map id → station. */
export async function loadStations(select) {
  return fillStations(select, await api("/api/v1/stations"));
}

/** Refill `select` from `list` (keeping the choice); returns a Map id → station. */
export function fillStations(select, list) {
  const chosen = select.value;
  const options = [new Option("Any idle station", "")];
  for (const s of list) {
    const kind = s.simulated ? "simulated" : s.kind;
    const option = new Option(`${s.name} — ${s.status} (${kind})`, String(s.id));
    option.dataset.name = s.name;
    option.dataset.status = s.status;
    options.push(option);
  }
  select.replaceChildren(...options);
  if ([...select.options].some((o) => o.value === chosen)) select.value = chosen;
  return new Map(list.map((s) => [s.id, s]));
}

/** The chosen station id, or null for any idle station. */
export function chosenStation(select) {
  return select.value === "" ? null : Number(select.value);
}

/** Keep `select` fresh with the pushed list (see watchStations); `onLoad` gets the Map
 * id → station each time. `_everyMs` is no longer used: the socket pushes every change. */
export function keepStationsFresh(select, _everyMs = 5000, onLoad = () => {}) {
  return watchStations((list) => onLoad(fillStations(select, list)));
}

/** A run's "where" in words: "simulated twin of S02 (model k=7.5, wn=35)" or the station. */
export function runPlace(run, stationName) {
  if (run.twin) return run.twin.label;
  if (run.twin_of_station_id != null) return `simulated twin of ${stationName(run.twin_of_station_id)}`;
  return "";
}

/**
 * Add "Run on the simulated twin" under the station picker `select`: a checkbox (the run then
 * executes on the server's simulator with the station's calibrated model, labelled as
 * simulated everywhere) and a hint that suggests it when no station is idle. Returns
 * `{checked(), update(stations)}`; call `update` with the Map from loadStations.
 */
export function twinChoice(select) {
  const field = select.closest(".field") || select.parentElement;
  const box = document.createElement("div");
  box.className = "field twin-choice";
  const label = document.createElement("label");
  label.className = "choice";
  const input = document.createElement("input");
  input.type = "checkbox";
  input.id = `${select.id}-twin`;
  input.dataset.field = "simulate";
  label.append(input, " Run on the simulated twin (the station's calibrated model, on the server)");
  const hint = document.createElement("p");
  hint.className = "hint";
  hint.id = `${select.id}-twin-hint`;
  hint.hidden = true;
  box.append(label, hint);
  field.after(box);
  return {
    checked: () => input.checked,
    update(stations) {
      const list = [...stations.values()];
      const idle = list.some((s) => s.status === "idle");
      hint.hidden = idle || list.length === 0;
      hint.textContent = idle ? "" : "No station is idle now: the simulated twin starts at once.";
    },
  };
}
