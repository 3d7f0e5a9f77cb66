// The controls of a course's page that change something, and how they show a refusal: each
// control has its own error slot right below it (the control is described by it and marked
// invalid), so the API's reason appears beside what was refused.

import { el, refusal } from "./people-ui.js";

/** The error slot of control `key`: a hidden `<p>` that `control` (if given) is described by. */
export function slotFor(key, control) {
  const slot = el("p", { className: "field-error", id: `${key}-error`, hidden: true, attrs: { role: "alert" } });
  if (control) control.setAttribute("aria-describedby", slot.id);
  return slot;
}

/** A labelled field: the label, the control and its error slot. */
export function field(label, control, slot) {
  return el("div", { className: "field" }, el("label", { htmlFor: control.id }, label), control, slot);
}

/** A `<details>` editor opened by a "summary" button: the page remembers it open by `key`. */
export function editor(key, summary, ...children) {
  return el("details", { className: "editor", dataset: { key } }, el("summary", {}, summary), ...children);
}

function clear(slot, control) {
  slot.hidden = true;
  slot.textContent = "";
  if (control) control.removeAttribute("aria-invalid");
}

/** Show `err` (an ApiError or a sentence) in `slot`, marking `control` invalid. */
export function refuse(slot, control, err) {
  slot.textContent = typeof err === "string" ? err : refusal(err);
  slot.hidden = false;
  if (control) control.setAttribute("aria-invalid", "true");
}

/**
 * The actions of a page section: `attempt(slot, control, work, {done, focus})` runs `work()`;
 * a refusal goes into `slot`, a success into the section's status line and redraws the page
 * (`reload({focus})`: the element with data-key `focus`, else the one that had the focus).
 */
export function actions({ status, reload }) {
  return {
    refuse,
    async attempt(slot, control, work, { done, focus } = {}) {
      clear(slot, control);
      status.hidden = true;
      try {
        await work();
      } catch (err) {
        refuse(slot, control, err);
        return false;
      }
      await reload({ focus });
      status.textContent = done || "Saved.";
      status.hidden = false;
      return true;
    },
  };
}

/**
 * Show a 422's problems beside the form's fields (`[data-field]` controls, each described by its
 * slot; `members.1` goes to `members`) and anything else in `box`.
 */
export function showFormError(form, box, err) {
  const loose = [];
  const problems = err && Array.isArray(err.fields) && err.fields.length ? err.fields : [{ field: "", msg: refusal(err) }];
  for (const { field: path, msg } of problems) {
    const name = path.replace(/\.\d+$/, "");
    const control = name ? form.querySelector(`[data-field="${name}"]`) : null;
    const slot = control ? document.getElementById(control.getAttribute("aria-describedby")) : null;
    if (slot) {
      refuse(slot, control, slot.hidden ? msg : `${slot.textContent}; ${msg}`);
    } else {
      loose.push(msg);
    }
  }
  box.textContent = loose.join("; ");
  box.hidden = loose.length === 0;
}

/** Hide every slot and the box of a form again. */
export function clearForm(form, box) {
  for (const control of form.querySelectorAll("[data-field]")) {
    const slot = document.getElementById(control.getAttribute("aria-describedby"));
    if (slot) clear(slot, control);
  }
  box.hidden = true;
}
