// The Lab 1 page's "recent runs" table (GET /api/v1/runs): one row per run with its status,
// sample count and downloads (the stored log; the camera's video where the course records). The
// run the page watches keeps its row current: its status as it changes and its live sample count
// while it runs (the API counts samples only once the log is stored, so a running run would
// otherwise show 0).

import { api } from "./api.js";
import { FINISHED, STATUS_LABEL } from "./run-watch.js";

export { FINISHED, STATUS_LABEL };
const SAMPLES = 4; // the column of the sample count

/** The stored log of run `runId` as csv, json or mat. */
export function dataUrl(runId, format) {
  return `/api/v1/runs/${runId}/data?format=${format}`;
}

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

function localDateTime(iso) {
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? "" : d.toLocaleString();
}

/** What the samples column says: the stored count, or where an unfinished run stands. */
function samplesText(run, live) {
  if (FINISHED.has(run.status)) return String(run.n_samples ?? 0);
  if (run.status === "running") return live > 0 ? String(live) : "running";
  return "–"; // queued or assigned: nothing recorded yet
}

function statusBadge(status) {
  return text("span", STATUS_LABEL[status] || status, `status status-${status}`);
}

function downloads(run) {
  const data = document.createElement("span");
  if (FINISHED.has(run.status) && run.n_samples > 0) {
    data.append(link(dataUrl(run.id, "csv"), "CSV", true), " · ",
      link(dataUrl(run.id, "json"), "JSON", true), " · ",
      link(dataUrl(run.id, "mat"), ".mat", true));
  } else {
    data.textContent = "–";
  }
  return data;
}

/** A recorded run's video (courses that record): its download joins the run's data links once
 * the API says it is kept (GET …/video/info); nothing for a run without one. */
async function addVideo(cell, run) {
  if (!FINISHED.has(run.status)) return;
  let info;
  try {
    info = await api(`/api/v1/runs/${run.id}/video/info`);
  } catch {
    return;
  }
  if (!info.recorded) return;
  const video = link(`/api/v1/runs/${run.id}/video`, "Video (AVI)", true);
  video.dataset.role = "video";
  if (cell.textContent === "–") cell.textContent = "";
  else cell.append(" · ");
  cell.append(video);
}

export class RunsTable {
  /**
   * @param {HTMLTableElement} table the table whose body receives the rows
   * @param {HTMLElement} empty shown when there are no runs
   * @param {{stationName: (id: number|null) => string, onPick: (run: object) => void}} options
   */
  constructor(table, empty, { stationName, onPick }) {
    this.table = table;
    this.empty = empty;
    this.stationName = stationName;
    this.onPick = onPick;
    this.watched = { id: null, status: null, live: 0 };
  }

  /** Fetch the team's last 10 runs and show them; the runs ([] when the request fails). */
  async load() {
    let runs;
    try {
      runs = await api("/api/v1/runs?limit=10");
    } catch {
      return [];
    }
    this.table.tBodies[0].replaceChildren(...runs.map((run) => this.row(run)));
    this.empty.hidden = runs.length > 0;
    const watched = runs.find((run) => run.id === this.watched.id);
    if (watched && FINISHED.has(watched.status)) this.watched.status = null; // the row is final
    this.showWatched();
    return runs;
  }

  row(run) {
    const tr = document.createElement("tr");
    tr.dataset.runId = String(run.id);
    const view = link(`${location.pathname}?run=${run.id}`, `#${run.id}`);
    view.addEventListener("click", (event) => {
      event.preventDefault();
      this.onPick(run);
    });
    const cells = [
      view,
      text("span", localDateTime(run.created_at)),
      text("span", this.stationName(run.station_id ?? run.requested_station_id) || "any"),
      statusBadge(run.status),
      text("span", samplesText(run, 0)),
      downloads(run),
    ];
    addVideo(cells[5], run);
    cells.forEach((content, i) => {
      const td = document.createElement("td");
      if (i === SAMPLES) td.className = "num";
      td.append(content);
      tr.append(td);
    });
    return tr;
  }

  /** The page now watches run `id` (null: none). */
  watch(id) {
    this.watched = { id, status: null, live: 0 };
  }

  /** The watched run's status changed (a finished run's row is refreshed by `load`). */
  setStatus(id, status) {
    if (id !== this.watched.id) return;
    this.watched.status = FINISHED.has(status) ? null : status;
    this.showWatched();
  }

  /** The watched run has `count` samples on the live plot. */
  setLiveCount(id, count) {
    if (id !== this.watched.id || count === this.watched.live) return;
    this.watched.live = count;
    this.showWatched();
  }

  showWatched() {
    const { id, status, live } = this.watched;
    const tr = id == null ? null : this.table.querySelector(`tr[data-run-id="${id}"]`);
    if (!tr || !status) return;
    tr.cells[3].replaceChildren(statusBadge(status));
    tr.cells[SAMPLES].textContent = samplesText({ status }, live);
  }
}
