// The Stations page's and the lab wall's dialogs: a station's reason for maintenance (the API's
// refusal shown beside the field) and a confirmation before an action that disturbs a student.
// Each dialog is built once per page, on first use.

import { api } from "./api.js";
import { clearErrors, showError } from "./form-errors.js";

function el(tag, props = {}, ...children) {
  const node = Object.assign(document.createElement(tag), props);
  node.append(...children);
  return node;
}

let reasonDialog = null;
let confirmDialog = null;

function buildReasonDialog() {
  const title = el("h2", { id: "maintenance-title" });
  const running = el("p", { id: "maintenance-running", className: "alert warn", hidden: true });
  const reason = el("textarea", { id: "maintenance-reason", rows: 3, maxLength: 500, required: true });
  reason.dataset.field = "reason";
  reason.setAttribute("aria-describedby", "reason-error maintenance-hint");
  const label = el("label", { htmlFor: "maintenance-reason" }, "Reason (shown with the station)");
  const hint = el("p", { id: "maintenance-hint", className: "hint" },
    "No new run starts on it until you return it to service.");
  const error = el("p", { id: "reason-error", className: "field-error", hidden: true });
  const box = el("p", { className: "alert error", role: "alert", hidden: true });
  const submit = el("button", { type: "submit", className: "primary", id: "maintenance-submit" },
    "Take out of service");
  const cancel = el("button", { type: "button", value: "cancel" }, "Cancel");
  const form = el("form", { method: "dialog", noValidate: true },
    title, running, el("div", { className: "field" }, label, reason, error), hint, box,
    el("div", { className: "dialog-buttons" }, submit, cancel));
  const dialog = el("dialog", { id: "maintenance-dialog", className: "station-dialog" }, form);
  dialog.setAttribute("aria-labelledby", "maintenance-title");
  document.body.append(dialog);
  cancel.addEventListener("click", () => dialog.close());
  return { dialog, form, title, running, reason, error, box, submit };
}

/**
 * Ask for the reason and take `station` ({id, name, runId, runWho}) out of service. Resolves to
 * the station as the API returns it, or null when the instructor cancels.
 */
export function takeOutOfService(station) {
  reasonDialog ??= buildReasonDialog();
  const d = reasonDialog;
  clearErrors(d.form, d.box);
  d.title.textContent = `Take ${station.name} out of service`;
  d.running.hidden = station.runId == null;
  d.running.textContent = station.runId == null ? "" :
    `Run #${station.runId}${station.runWho ? ` of ${station.runWho}` : ""} is going on: ` +
    "it runs to its end, then the station takes no more runs.";
  d.submit.textContent = station.runId == null ? "Take out of service" : "Take out of service after this run";
  d.reason.value = "";
  return new Promise((resolve) => {
    let done = null;
    const submit = async (event) => {
      event.preventDefault();
      clearErrors(d.form, d.box);
      const reason = d.reason.value.trim();
      if (!reason) {
        showFieldError(d, "Say why, for the students and the other staff (up to 500 characters).");
        return;
      }
      d.submit.disabled = true;
      try {
        done = await api(`/api/v1/stations/${station.id}/maintenance`, { method: "POST", json: { reason } });
        d.dialog.close();
      } catch (err) {
        showError(d.form, d.box, err);
      } finally {
        d.submit.disabled = false;
      }
    };
    d.form.addEventListener("submit", submit);
    d.dialog.addEventListener("close", () => {
      d.form.removeEventListener("submit", submit);
      resolve(done);
    }, { once: true });
    d.dialog.showModal();
    d.reason.focus();
  });
}

function showFieldError(d, message) {
  d.error.textContent = message;
  d.error.hidden = false;
  d.reason.setAttribute("aria-invalid", "true");
  d.reason.focus();
}

function buildConfirmDialog() {
  const title = el("h2", { id: "confirm-title" });
  const text = el("p", { id: "confirm-text" });
  const yes = el("button", { type: "submit", className: "danger", value: "yes", id: "confirm-yes" });
  const no = el("button", { type: "submit", value: "no", id: "confirm-no" }, "Keep it running");
  const form = el("form", { method: "dialog" }, title, text, el("div", { className: "dialog-buttons" }, yes, no));
  const dialog = el("dialog", { id: "confirm-dialog", className: "station-dialog" }, form);
  dialog.setAttribute("aria-labelledby", "confirm-title");
  dialog.setAttribute("aria-describedby", "confirm-text");
  document.body.append(dialog);
  return { dialog, title, text, yes, no };
}

/** Ask before disturbing a student: resolves true when `confirm` is clicked. */
export function confirmAction({ title, text, confirm }) {
  confirmDialog ??= buildConfirmDialog();
  const d = confirmDialog;
  d.title.textContent = title;
  d.text.textContent = text;
  d.yes.textContent = confirm;
  d.dialog.returnValue = "";
  return new Promise((resolve) => {
    d.dialog.addEventListener("close", () => resolve(d.dialog.returnValue === "yes"), { once: true });
    d.dialog.showModal();
    d.no.focus();
  });
}
