// The station picker: "Any idle station" and every station with its status.

import { api } from "./api.js";

/** Fetch the stations and refill `select` (keeping the choice); returns a Map id → station. */
export async function loadStations(select) {
  const list = await api("/api/v1/stations");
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

/** Keep `select` fresh every `everyMs`; a failed refresh keeps the last list; `onLoad` gets
 * the Map id → station. */
export function keepStationsFresh(select, everyMs = 5000, onLoad = () => {}) {
  const refresh = () => loadStations(select).then(onLoad, () => {});
  refresh();
  return setInterval(refresh, everyMs);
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
