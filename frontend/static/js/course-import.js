// The class-list import on a course page: choose a file → dry run (preview or every bad row)
// → confirm → the new accounts' initial passwords, offered once as a CSV download.

import { csrfToken } from "./api.js";
import { cell, downloadText } from "./people-ui.js";

const $ = (id) => document.getElementById(id);

async function post(courseId, file, dryRun) {
  const params = new URLSearchParams({
    dry_run: String(dryRun),
    max_team_size: $("import-team-size").value || "2",
    create_groups: String($("import-create-groups").checked),
  });
  const response = await fetch(`/api/v1/courses/${courseId}/import?${params}`, {
    method: "POST",
    headers: { "Content-Type": "text/csv", "X-CSRF-Token": csrfToken(), Accept: "application/json" },
    body: file,
    credentials: "same-origin",
  });
  let body = null;
  try {
    body = await response.json();
  } catch {
    body = null;
  }
  return { status: response.status, body };
}

function showProblems(detail) {
  const rows = detail.map((d) => {
    const tr = document.createElement("tr");
    tr.append(cell(String(d.line ?? ""), "num"), cell(d.field ?? "(row)"), cell(d.msg));
    return tr;
  });
  $("import-errors").tBodies[0].replaceChildren(...rows);
  $("import-errors-wrap").hidden = false;
  $("import-summary").textContent = `${detail.length} problem(s): fix the file and check it again.`;
}

function showPlan(result) {
  const rows = result.rows.map((r) => {
    const tr = document.createElement("tr");
    tr.dataset.action = r.action;
    tr.append(
      cell(String(r.line), "num"),
      cell(r.username),
      cell(r.action, `action-${r.action}`),
      cell(r.group),
      cell(r.team),
      cell(r.changes.join(", ") || "–"),
    );
    return tr;
  });
  $("import-preview").tBodies[0].replaceChildren(...rows);
  $("import-preview-wrap").hidden = false;
  const verb = result.dry_run ? "Would create" : "Created";
  const extra = [];
  if (result.groups_created.length) extra.push(`groups ${result.groups_created.join(", ")}`);
  if (result.teams_created.length) extra.push(`${result.teams_created.length} team(s)`);
  $("import-summary").textContent =
    `${verb} ${result.created} account(s); ${result.updated} updated, ${result.unchanged} unchanged` +
    (extra.length ? `; new ${extra.join(", ")}` : "") + ".";
}

function reset() {
  for (const id of ["import-error", "import-errors-wrap", "import-preview-wrap", "import-confirm", "import-credentials"]) {
    $(id).hidden = true;
  }
  $("import-summary").textContent = "";
}

/** Wire the import form of course `courseId`; `onImported()` reloads the page's tables. */
export function setupImport(courseId, onImported) {
  let credentials = "";
  const run = async (dryRun) => {
    const file = $("import-file").files[0];
    reset();
    if (!file) {
      $("import-error").textContent = "Choose a CSV file first.";
      $("import-error").hidden = false;
      return;
    }
    let reply;
    try {
      reply = await post(courseId, file, dryRun);
    } catch {
      reply = { status: 0, body: { detail: "cannot reach the server: check your connection" } };
    }
    const { status, body } = reply;
    if (status === 200) {
      showPlan(body);
      $("import-confirm").textContent = `Import ${body.rows.length} row(s)`;
      $("import-confirm").hidden = !dryRun;
      if (!dryRun) {
        credentials = body.credentials_csv;
        $("import-credentials").hidden = !credentials;
        onImported();
      }
    } else if (status === 422 && Array.isArray(body?.detail)) {
      showProblems(body.detail);
    } else {
      $("import-error").textContent = `Import failed: ${typeof body?.detail === "string" ? body.detail : status}`;
      $("import-error").hidden = false;
    }
  };
  $("import-form").addEventListener("submit", (event) => {
    event.preventDefault();
    run(true);
  });
  $("import-file").addEventListener("change", reset);
  $("import-confirm").addEventListener("click", () => run(false));
  $("import-download").addEventListener("click", () => downloadText("initial-passwords.csv", credentials));
}
