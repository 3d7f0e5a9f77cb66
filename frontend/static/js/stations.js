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

/** Keep `select` fresh every `everyMs`; a failed refresh keeps the last list. */
export function keepStationsFresh(select, everyMs = 5000, onLoad = () => {}) {
  const refresh = () => loadStations(select).then(onLoad, () => {});
  refresh();
  return setInterval(refresh, everyMs);
}
