// The student's Lab 1 page: station picker, pulse run submission, live plot, downloads, history.

import { api, ApiError } from "./api.js";
import { LivePlot } from "./live-plot.js";
import { RunStream } from "./run-stream.js";

const FINISHED = new Set(["completed", "failed", "cancelled", "interrupted"]);
const STATUS_LABEL = {
  queued: "Queued",
  assigned: "Assigned",
  running: "Running",
  completed: "Completed",
  failed: "Failed",
  interrupted: "Interrupted",
  cancelled: "Cancelled",
};
const $ = (id) => document.getElementById(id);

const form = $("run-form");
const select = $("station");
const startButton = $("start");
const cancelButton = $("cancel");
const stations = new Map(); // id → station
let current = null; // the run being watched: {id, status, run, stream, poll}

const plot = new LivePlot($("plot"), {
  onDraw: (p) => {
    $("sample-count").textContent = String(p.count);
  },
});

function text(tag, content, className) {
  const el = document.createElement(tag);
  if (content !== undefined) el.textContent = content;
  if (className) el.className = className;
  return el;
}

function link(href, label, download = false) {
  const a = text("a", label);
  a.href = href;
  if (download) a.setAttribute("download", "");
  return a;
}

function localTime(iso) {
  if (!iso) return "";
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? "" : d.toLocaleTimeString();
}

function localDateTime(iso) {
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? "" : d.toLocaleString();
}

function stationName(id) {
  if (id == null) return "";
  const s = stations.get(id);
  return s ? s.name : `station ${id}`;
}

function dataUrl(runId, format) {
  return `/api/v1/runs/${runId}/data?format=${format}`;
}

// ---- stations ---------------------------------------------------------------------------------

async function loadStations() {
  let list;
  try {
    list = await api("/api/v1/stations");
  } catch {
    return; // keep the last list; the next refresh will try again
  }
  stations.clear();
  for (const s of list) stations.set(s.id, s);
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
  if (current) showStation(current.run);
}

// ---- the form ---------------------------------------------------------------------------------

function numberOf(id) {
  const raw = $(id).value.trim();
  return raw === "" ? null : Number(raw);
}

function requestBody() {
  return {
    station_id: select.value === "" ? null : Number(select.value),
    ts_ms: numberOf("ts_ms"),
    duration_s: numberOf("duration_s"),
    reference: {
      kind: "pulse",
      amplitude: numberOf("amplitude"),
      width_s: numberOf("width_s"),
      period_s: numberOf("period_s"),
    },
    controller: { kind: "open_loop" },
  };
}

function clearErrors() {
  $("form-error").hidden = true;
  for (const el of form.querySelectorAll(".field-error")) {
    el.hidden = true;
    el.textContent = "";
  }
  for (const el of form.querySelectorAll("[aria-invalid]")) el.removeAttribute("aria-invalid");
}

/** The input for an error location: exact, or ignoring a tagged union's tag ("reference.pulse.x"). */
function inputFor(field) {
  const parts = field.split(".");
  for (const input of form.querySelectorAll("[data-field]")) {
    const own = input.dataset.field.split(".");
    if (own.join(".") === field) return input;
    if (own[0] === parts[0] && own.at(-1) === parts.at(-1) && own.length > 1) return input;
  }
  return null;
}

function showError(err) {
  const box = $("form-error");
  const loose = [];
  if (err instanceof ApiError && err.fields.length) {
    for (const { field, msg } of err.fields) {
      const input = field ? inputFor(field) : null;
      const slot = input ? $(`${input.dataset.field}-error`) : null;
      if (slot) {
        slot.textContent = slot.textContent ? `${slot.textContent}; ${msg}` : msg;
        slot.hidden = false;
        input.setAttribute("aria-invalid", "true");
      } else {
        loose.push(field ? `${field}: ${msg}` : msg);
      }
    }
    box.textContent = loose.length ? loose.join("; ") : "Please correct the marked fields.";
  } else {
    box.textContent = err instanceof Error ? err.message : String(err);
  }
  box.hidden = false;
}

form.addEventListener("submit", async (event) => {
  event.preventDefault();
  clearErrors();
  startButton.disabled = true;
  try {
    const run = await api("/api/v1/runs", { method: "POST", json: requestBody() });
    watch(run);
    loadRuns();
  } catch (err) {
    showError(err);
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
  const el = $("run-status");
  el.dataset.status = status;
  el.className = `status status-${status}`;
  el.textContent = detail ? `${STATUS_LABEL[status] || status} — ${detail}` : STATUS_LABEL[status] || status;
}

function showStation(run) {
  const name = stationName(run.station_id ?? run.requested_station_id);
  const sim = run.simulated ? " (simulated)" : "";
  $("run-station").textContent = name ? `Station ${name}${sim}` : "Any idle station";
}

function statusDetail(run) {
  if (run.status === "queued") {
    const parts = [];
    if (run.queue_position != null) parts.push(`position ${run.queue_position} in the queue`);
    const eta = localTime(run.estimated_start_at);
    if (eta) parts.push(`starts about ${eta}`);
    return parts.join(", ");
  }
  if (run.status === "assigned") return "starting";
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
  history.replaceState(null, "", `/lab?run=${run.id}`);
  $("run-id").textContent = `#${run.id}`;
  $("run-note").textContent = "";
  $("downloads").hidden = true;
  plot.reset({ ts_ms: run.ts_ms, duration_s: run.duration_s });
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
    },
    onFrame: (frame) => {
      if (frame.isLog) plot.replaceAll(plot.columns, frame.columns);
      else plot.place(frame.firstIndex, frame.columns);
    },
    onGap: () => {
      $("run-note").textContent = "Some live samples were missed; the complete log follows at the end.";
    },
    onStatus: (message) => {
      watched.status = message.status;
      watched.run.status = message.status;
      setStatus(message.status, statusDetail(watched.run));
      if (message.status !== "queued") refreshRun(watched);
    },
    onEnd: (message) => finish(message),
    onDenied: (reason) => {
      $("run-note").textContent = `Live view refused: ${reason}`;
    },
  });
  // While queued, poll for the queue position; otherwise poll only when the socket is down.
  watched.poll = setInterval(() => {
    if (watched.ended) return;
    if (watched.status === "queued" || !watched.stream.open) refreshRun(watched);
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
  watched.status = message.status;
  setActive(false);
  const reason = message.reason && message.status !== "completed" && message.reason !== message.status
    ? message.reason : "";
  setStatus(message.status, reason);
  try {
    const full = await api(dataUrl(watched.id, "json"));
    if (current !== watched) return;
    plot.replaceAll(full.columns, full.columns.map((name) => full.data[name]));
    showDownloads(watched.id);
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

async function loadRuns() {
  let runs;
  try {
    runs = await api("/api/v1/runs?limit=10");
  } catch {
    return [];
  }
  const rows = runs.map((run) => {
    const tr = document.createElement("tr");
    tr.dataset.runId = String(run.id);
    const view = link(`/lab?run=${run.id}`, `#${run.id}`);
    view.addEventListener("click", (event) => {
      event.preventDefault();
      watch(run);
    });
    const cells = [
      view,
      text("span", localDateTime(run.created_at)),
      text("span", stationName(run.station_id ?? run.requested_station_id) || "any"),
      text("span", STATUS_LABEL[run.status] || run.status, `status status-${run.status}`),
      text("span", String(run.n_samples ?? 0)),
    ];
    const data = document.createElement("span");
    if (FINISHED.has(run.status) && run.n_samples > 0) {
      data.append(link(dataUrl(run.id, "csv"), "CSV", true), " · ",
        link(dataUrl(run.id, "json"), "JSON", true), " · ",
        link(dataUrl(run.id, "mat"), ".mat", true));
    } else {
      data.textContent = "–";
    }
    cells.push(data);
    cells.forEach((content, i) => {
      const td = document.createElement("td");
      if (i === 4) td.className = "num";
      td.append(content);
      tr.append(td);
    });
    return tr;
  });
  $("runs").tBodies[0].replaceChildren(...rows);
  $("runs-empty").hidden = runs.length > 0;
  return runs;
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
  setInterval(loadStations, 5000);
}

main();
