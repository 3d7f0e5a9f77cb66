// A station's camera, idle or not, in a dialog: staff only (/ws/stations/{id}/video, see
// app/realtime/camera_ws.py). The newest picture is shown with the run it was taken in, or
// "idle"; "Camera lost" with the reason when the camera fails. Closing the dialog closes the
// socket, so the station's agent stops capturing when nobody else watches.

import { wsUrl } from "./api.js";
import { decodeVideoFrame } from "./camera-view.js";

let view = null;

function el(tag, props = {}, ...children) {
  const node = Object.assign(document.createElement(tag), props);
  node.append(...children);
  return node;
}

function build() {
  const title = el("h2", { id: "camera-title" });
  const close = el("button", { type: "button", id: "camera-close" }, "Close");
  const img = el("img", { className: "camera-picture", alt: "" });
  const caption = el("p", { className: "camera-caption", id: "camera-caption" }, "Waiting for a picture…");
  caption.setAttribute("role", "status");
  const dialog = el("dialog", { id: "camera-dialog", className: "station-dialog camera-dialog" },
    el("div", { className: "card-head" }, title, close), img, caption);
  dialog.setAttribute("aria-labelledby", "camera-title");
  document.body.append(dialog);
  close.addEventListener("click", () => dialog.close());
  dialog.addEventListener("close", () => stop());
  return { dialog, title, img, caption, ws: null, url: null };
}

function stop() {
  if (view.ws && view.ws.readyState <= WebSocket.OPEN) view.ws.close();
  view.ws = null;
  if (view.url) URL.revokeObjectURL(view.url);
  view.url = null;
}

function show(frame) {
  if (frame.lost) {
    view.dialog.dataset.state = "lost";
    view.caption.textContent = `Camera lost: ${new TextDecoder().decode(frame.picture)}`;
    return;
  }
  const url = URL.createObjectURL(new Blob([frame.picture], { type: "image/jpeg" }));
  view.img.src = url;
  if (view.url) URL.revokeObjectURL(view.url);
  view.url = url;
  view.dialog.dataset.state = "live";
  view.dialog.dataset.runId = String(frame.runId);
  view.caption.textContent = frame.runId ? `Run #${frame.runId}, t = ${frame.runTS.toFixed(2)} s` : "Idle";
}

/** Open the camera of `station` ({id, name}). */
export function openCamera(station) {
  view ??= build();
  stop();
  view.title.textContent = `${station.name} · camera`;
  view.img.alt = `${station.name}: the station's camera`;
  view.img.removeAttribute("src");
  view.caption.textContent = "Waiting for a picture… (a station without a camera sends none)";
  view.dialog.dataset.state = "waiting";
  const ws = new WebSocket(wsUrl(`/ws/stations/${station.id}/video`));
  ws.binaryType = "arraybuffer";
  view.ws = ws;
  ws.onmessage = (event) => {
    if (typeof event.data === "string" || view.ws !== ws) return;
    const frame = decodeVideoFrame(event.data);
    if (frame) show(frame);
  };
  ws.onclose = (event) => {
    if (view.ws === ws && event.code === 1008) view.caption.textContent = `Camera refused: ${event.reason}`;
  };
  view.dialog.showModal();
}
