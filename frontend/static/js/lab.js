// The Lab 1 page's run: station picker, pulse run submission, live plot and wheel, downloads,
// history (runs-table.js). It announces the run it shows on `document` ("lab:run" when it
// starts watching one, "lab:data" with the stored log) for lab1.js, which fits the model.

import { api } from "./api.js";
import { CameraView } from "./camera-view.js";
import { clearErrors, showError } from "./form-errors.js";
import { LivePlot } from "./live-plot.js";
import { exportButtons } from "./plot-export.js";
import { plainRefusal } from "./refusals.js";
import { RunStream } from "./run-stream.js";
import { dataUrl, FINISHED, RunsTable, STATUS_LABEL } from "./runs-table.js";
import { queueDetail, queueFields } from "./run-watch.js";
import { keepStationsFresh, loadStations as fillStations, runPlace, twinChoice } from "./stations.js";
import { lastFinite, Wheel } from "./wheel.js";

const $ = (id) => document.getElementById(id);

const form = $("run-form");
const select = $("station");
const startButton = $("start");
const cancelButton = $("cancel");
const stations = new Map(); // id → station
const twin = twinChoice(select);
let current = null; // the run being watched: {id, status, run, stream, poll}

const runsTable = new RunsTable($("runs"), $("runs-empty"), { stationName, onPick: (run) => watch(run) });
const wheel = new Wheel($("wheel"));
const plot = new LivePlot($("plot"), {
  onDraw: (p) => {
    $("sample-count").textContent = String(p.count);
    wheel.set(lastFinite(p.data.y_deg, p.length));
    if (current && !current.ended) runsTable.setLiveCount(current.id, p.count);
  },
});

const camera = new CameraView($("camera"));
// The picture shown is the one taken at the plot's cursor time (the newest off the plot).
plot.uplot.hooks.setCursor = [
  ...(plot.uplot.hooks.setCursor || []),
  (u) => camera.showAt(u.cursor.idx == null ? null : u.data[0][u.cursor.idx]),
];

const CSV_COLUMNS = ["t_s", "r", "y_deg", "u"];
const plotTools = exportButtons(() => `lab1-run${current ? current.id : ""}`, "Motor angle and input", () => ({
  uplot: plot.uplot,
  title: `Lab 1: run #${current ? current.id : ""}, angle y and input u`,
  names: CSV_COLUMNS,
  columns: CSV_COLUMNS.map((name) => plot.data[name].subarray(0, plot.length)),
}));
plotTools.id = "plot-tools";
$("plot").parentElement.after(plotTools); // below the plot and its wheel

function announce(name, detail) {
  document.dispatchEvent(new CustomEvent(name, { detail }));
}

function stationName(id) {
  if (id == null) return "";
  const s = stations.get(id);
  return s ? s.name : `station ${id}`;
}

// ---- stations ---------------------------------------------------------------------------------

async function loadStations() {
  let found;
  try {
    found = await fillStations(select);
  } catch {
    return; // keep the last list; the next push will bring it
  }
  useStations(found);
}

function useStations(found) {
  stations.clear();
  for (const [id, s] of found) stations.set(id, s);
  twin.update(stations);
  if (current) showStation(current.run);
}

// ---- the form ---------------------------------------------------------------------------------

function numberOf(id) {
  const raw = $(id).value.trim();
  return raw === "" ? null : Number(raw);
}

const FIELD_NAMES = {
  station_id: ["the station"],
  "reference.amplitude": ["the amplitude", "power units"],
  "reference.amplitude2": ["the second pulse height", "power units"],
  "reference.width_s": ["the width", "s"],
  "reference.period_s": ["the period", "s"],
  duration_s: ["the duration", "s"],
  ts_ms: ["the sample period", "ms"],
};

function requestBody() {
  const reference = {
    kind: "pulse",
    amplitude: numberOf("amplitude"),
    width_s: numberOf("width_s"),
    period_s: numberOf("period_s"),
  };
  const second = numberOf("amplitude2");
  if (second !== null) reference.amplitude2 = second; // two heights: the fit finds the dead zone
  return {
    station_id: select.value === "" ? null : Number(select.value),
    simulate: twin.checked(),
    ts_ms: numberOf("ts_ms"),
    duration_s: numberOf("duration_s"),
    reference,
    controller: { kind: "open_loop" },
  };
}

form.addEventListener("submit", async (event) => {
  event.preventDefault();
  clearErrors(form, $("form-error"));
  startButton.disabled = true;
  try {
    const run = await api("/api/v1/runs", { method: "POST", json: requestBody() });
    watch(run);
    loadRuns();
  } catch (err) {
    showError(form, $("form-error"), plainRefusal(err, FIELD_NAMES));
    startButton.disabled = false;
  }
});

cancelButton.addEventListener("click", async () => {
  if (!current) return;
  cancelButton.disabled = true;
  try {
    const run = await api(`/api/v1/runs/${current.id}/cancel`, { method: "POST" });
    update(run);
  } catch (err) {
    $("run-note").textContent = `Cannot cancel: ${err.message}`;
    cancelButton.disabled = false;
  }
});

// ---- the run being watched --------------------------------------------------------------------

function setStatus(status, detail = "") {
  if (current) runsTable.setStatus(current.id, status);
  const el = $("run-status");
  el.dataset.status = status;
  el.className = `status status-${status}`;
  el.textContent = detail ? `${STATUS_LABEL[status] || status} — ${detail}` : STATUS_LABEL[status] || status;
}

function showStation(run) {
  const place = runPlace(run, stationName);
  if (place) {
    $("run-station").textContent = place.charAt(0).toUpperCase() + place.slice(1);
    return;
  }
  const name = stationName(run.station_id ?? run.requested_station_id);
  const sim = run.simulated ? " (simulated)" : "";
  $("run-station").textContent = name ? `Station ${name}${sim}` : "Any idle station";
}

function statusDetail(run) {
  if (run.status === "queued") return queueDetail(run);
  if (run.status === "assigned") return "starting";
  if (run.status === "running" && run.twin_of_station_id != null) return "live on the simulated twin";
  if (run.status === "running") return run.station_id != null ? `live on ${stationName(run.station_id)}` : "live";
  if (run.status !== "completed" && run.status_reason !== run.status && run.status_reason) {
    return run.status_reason;
  }
  return "";
}

/** Take a fresh RunRead (from a POST, a poll or a cancel). */
function update(run) {
  if (!current || run.id !== current.id) return;
  current.run = { ...current.run, ...run };
  showStation(current.run);
  if (current.ended) return;
  current.status = run.status;
  setStatus(run.status, statusDetail(run));
  camera.follow(current.run);
  if (FINISHED.has(run.status) && !(current.stream && current.stream.open)) {
    finish({ status: run.status, reason: run.status_reason, n_samples: run.n_samples });
  }
}

function setActive(active) {
  startButton.disabled = active;
  cancelButton.hidden = !active;
  cancelButton.disabled = !active;
}

function stopWatching() {
  if (!current) return;
  if (current.stream) current.stream.close();
  clearInterval(current.poll);
  current = null;
}

function watch(run) {
  stopWatching();
  const watched = { id: run.id, status: run.status, run, ended: false, stream: null, poll: 0 };
  current = watched;
  runsTable.watch(run.id);
  history.replaceState(null, "", `${location.pathname}?run=${run.id}`);
  announce("lab:run", { run });
  $("run-id").textContent = `#${run.id}`;
  $("run-note").textContent = "";
  $("downloads").hidden = true;
  plot.reset({ ts_ms: run.ts_ms, duration_s: run.duration_s });
  camera.reset();
  setActive(!FINISHED.has(run.status));
  update(run);
  if (FINISHED.has(run.status)) return; // update() has fetched the stored data
  watched.stream = new RunStream(run.id, {
    onHello: (hello) => {
      plot.reset(hello);
      if (hello.station_id != null) {
        watched.run = { ...watched.run, station_id: hello.station_id, simulated: hello.simulated };
        showStation(watched.run);
      }
      if (!FINISHED.has(hello.status) && hello.status !== watched.status) {
        watched.status = hello.status;
        setStatus(hello.status, statusDetail({ ...watched.run, status: hello.status }));
      }
      camera.follow({ ...watched.run, status: hello.status });
    },
    onFrame: (frame) => {
      if (frame.isLog) plot.replaceAll(plot.columns, frame.columns);
      else plot.place(frame.firstIndex, frame.columns);
    },
    onGap: () => {
      $("run-note").textContent = "Some live samples were missed; the complete log follows at the end.";
    },
    onLive: (message) => {
      $("run-note").textContent =
        message.state === "interrupted"
          ? "Live data interrupted: the server lost its link to the other lab servers. The run goes on and its complete log is stored."
          : "Live data is back; samples missed meanwhile are in the complete log at the end.";
    },
    onStatus: (message) => {
      watched.status = message.status;
      watched.run.status = message.status;
      setStatus(message.status, statusDetail(watched.run));
      if (message.status !== "queued") refreshRun(watched);
    },
    onQueue: (message) => {
      watched.run = { ...watched.run, ...queueFields(message) };
      if (watched.status === "queued") setStatus("queued", statusDetail(watched.run));
    },
    onEnd: (message) => finish(message),
    onDenied: (reason) => {
      $("run-note").textContent = `Live view refused: ${reason}`;
    },
  });
  // The socket pushes the queue position and status changes; poll only while it is down.
  watched.poll = setInterval(() => {
    if (!watched.ended && !watched.stream.open) refreshRun(watched);
  }, 1000);
}

async function refreshRun(watched) {
  try {
    update(await api(`/api/v1/runs/${watched.id}`));
  } catch {
    /* the next poll tries again */
  }
}

async function finish(message) {
  const watched = current;
  if (!watched || watched.ended) return;
  watched.ended = true;
  clearInterval(watched.poll);
  camera.stop();
  watched.status = message.status;
  setActive(false);
  const reason = message.reason && message.status !== "completed" && message.reason !== message.status
    ? message.reason : "";
  setStatus(message.status, reason);
  try {
    const full = await api(dataUrl(watched.id, "json"));
    if (current !== watched) return;
    plot.replaceAll(full.columns, full.columns.map((name) => full.data[name]));
    wheel.set(lastFinite(full.data.y_deg ?? []));
    wheel.announce();
    showDownloads(watched.id);
    announce("lab:data", { run: { ...watched.run, status: message.status }, data: full });
    if (full.complete === false) $("run-note").textContent = "The stored log is incomplete.";
  } catch (err) {
    if (current === watched) {
      $("run-note").textContent = message.n_samples === 0 ? "No samples were recorded." : `No data: ${err.message}`;
    }
  }
  loadRuns();
  loadStations();
}

function showDownloads(runId) {
  $("download-csv").href = dataUrl(runId, "csv");
  $("download-json").href = dataUrl(runId, "json");
  $("download-mat").href = dataUrl(runId, "mat");
  $("downloads").hidden = false;
}

// ---- recent runs ------------------------------------------------------------------------------

function loadRuns() {
  return runsTable.load();
}

$("refresh-runs").addEventListener("click", () => loadRuns());

// ---- start ------------------------------------------------------------------------------------

async function main() {
  await loadStations();
  const runs = await loadRuns();
  const wanted = Number(new URLSearchParams(location.search).get("run"));
  if (wanted > 0) {
    try {
      watch(await api(`/api/v1/runs/${wanted}`));
    } catch (err) {
      $("run-note").textContent = `Run ${wanted}: ${err.message}`;
    }
  } else {
    const active = runs.find((run) => !FINISHED.has(run.status));
    if (active) watch(active);
  }
  keepStationsFresh(select, 5000, useStations);
}

main();
