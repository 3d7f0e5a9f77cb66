// Small DOM helpers shared by the settings and course pages: elements, table cells, dates, copy,
// download, and the words of an API refusal.

/** A <td> holding text or a node. */
export function cell(content, className) {
  const td = document.createElement("td");
  if (className) td.className = className;
  if (content instanceof Node) td.append(content);
  else td.textContent = content ?? "–";
  return td;
}

/** A <button type="button"> that runs `onClick`. */
export function button(label, onClick, className) {
  const b = document.createElement("button");
  b.type = "button";
  b.textContent = label;
  if (className) b.className = className;
  b.addEventListener("click", onClick);
  return b;
}

/** A <time> for an ISO timestamp ("never" for null). */
export function when(iso) {
  const t = document.createElement("time");
  if (!iso) {
    t.textContent = "never";
    return t;
  }
  t.dateTime = iso;
  t.textContent = new Date(iso).toLocaleString();
  return t;
}

/** Copy `text` to the clipboard and say so in `status` (falls back to selecting `source`). */
export async function copyText(text, status, source) {
  try {
    await navigator.clipboard.writeText(text);
    status.textContent = "Copied.";
  } catch {
    if (source) window.getSelection().selectAllChildren(source);
    status.textContent = "Press Ctrl+C to copy the selected text.";
  }
}

/** Offer `text` as a file download called `name`. */
export function downloadText(name, text, type = "text/csv") {
  const url = URL.createObjectURL(new Blob([text], { type }));
  const a = document.createElement("a");
  a.href = url;
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

/** An element with properties (`className`, `id`, `hidden`, `dataset: {}`, attributes in `attrs: {}`)
 * and children (nodes or text; null and false are skipped). */
export function el(tag, props = {}, ...children) {
  const node = document.createElement(tag);
  const { dataset, attrs, ...rest } = props;
  Object.assign(node, rest);
  Object.assign(node.dataset, dataset || {});
  for (const [name, value] of Object.entries(attrs || {})) node.setAttribute(name, value);
  node.append(...children.filter((c) => c != null && c !== false));
  return node;
}

/** The words of an API refusal, without the field paths a 422 puts in front of them. */
export function refusal(err) {
  if (err && Array.isArray(err.fields) && err.fields.length) return err.fields.map((f) => f.msg).join("; ");
  return err instanceof Error ? err.message : String(err);
}

/** A student as people know them: "Anna Page (anna)", or the username alone. */
export function personName(p) {
  return p.display_name && p.display_name !== p.username ? `${p.display_name} (${p.username})` : p.username;
}
