// The lab wall's camera thumbnails: /ws/lab/video (app/realtime/camera_ws.py) sends each
// station's newest picture at most once a second; it goes on the station's tile (a small <img>
// below the plot, made on the first picture: stations without a camera get none). A LOST notice
// says "camera lost" on the tile. Reconnects like the wall's own socket.

import { wsUrl } from "./api.js";
import { decodeVideoFrame } from "./camera-view.js";

const CLOSE_POLICY = 1008;

function thumb(tile) {
  let box = tile.root.querySelector(".tile-camera");
  if (!box) {
    box = document.createElement("figure");
    box.className = "tile-camera";
    const img = document.createElement("img");
    img.alt = `${tile.name.textContent}: the station's camera`;
    const note = document.createElement("figcaption");
    box.append(img, note);
    tile.plotEl.after(box);
  }
  return box;
}

/** @param {Map<number, {root: HTMLElement, plotEl: HTMLElement, name: HTMLElement}>} tiles */
export function watchCameras(tiles, retryMs = 1000) {
  const urls = new Map(); // station id → the object URL shown
  const ws = new WebSocket(wsUrl("/ws/lab/video"));
  ws.binaryType = "arraybuffer";
  ws.onopen = () => {
    retryMs = 1000;
  };
  ws.onmessage = (event) => {
    if (typeof event.data === "string") return;
    const frame = decodeVideoFrame(event.data);
    const tile = frame && tiles.get(frame.stationId);
    if (!tile) return;
    const box = thumb(tile);
    const note = box.querySelector("figcaption");
    if (frame.lost) {
      box.dataset.state = "lost";
      note.textContent = "camera lost";
      return;
    }
    const url = URL.createObjectURL(new Blob([frame.picture], { type: "image/jpeg" }));
    if (urls.has(frame.stationId)) URL.revokeObjectURL(urls.get(frame.stationId));
    urls.set(frame.stationId, url);
    box.querySelector("img").src = url;
    box.dataset.state = "live";
    box.dataset.runId = String(frame.runId);
    note.textContent = "";
  };
  ws.onclose = (event) => {
    for (const url of urls.values()) URL.revokeObjectURL(url);
    if (event.code === CLOSE_POLICY) return;
    setTimeout(() => watchCameras(tiles, Math.min(retryMs * 2, 10000)), retryMs);
  };
}
