// Client-side downloads of a plot: PNG (uPlot's canvas, which holds the axes, composed with a
// title and the legend onto an offscreen canvas) and its data as CSV. No server round trip.

/** Save `blob` as `filename` through a temporary object URL. */
export function downloadBlob(blob, filename) {
  const url = URL.createObjectURL(blob);
  const a = document.createElement("a");
  a.href = url;
  a.download = filename;
  a.hidden = true;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}

// A text cell starting like this is run as a formula by spreadsheets (app/core/csv_export.py).
const FORMULA_START = /^[=+\-@\t\r]/;

/** A text cell: a formula start gets a leading ', and a comma, quote or line break quotes it. */
function textCell(s) {
  const text = FORMULA_START.test(s) ? `'${s}` : s;
  return /[",\n\r]/.test(text) ? `"${text.replaceAll('"', '""')}"` : text;
}

/** A CSV cell: 10 significant digits, so 3·0.1 reads 0.3 and float32 samples lose their noise. */
function cell(v) {
  if (v == null || (typeof v === "number" && !Number.isFinite(v))) return "";
  if (typeof v !== "number") return textCell(String(v));
  if (Number.isInteger(v)) return String(v);
  return String(Number(v.toPrecision(10)));
}

/** CSV text: a header of `names`, then one row per index of the equally long `columns`; a
 * label typed as `=HYPERLINK(…)` stays text in a spreadsheet, a negative number a number. */
export function csvText(names, columns) {
  const n = columns.reduce((m, c) => Math.max(m, c ? c.length : 0), 0);
  const lines = [names.map((name) => textCell(String(name))).join(",")];
  for (let i = 0; i < n; i++) lines.push(columns.map((c) => cell(c ? c[i] : null)).join(","));
  return `${lines.join("\n")}\n`;
}

export function downloadCsv(names, columns, filename) {
  downloadBlob(new Blob([csvText(names, columns)], { type: "text/csv" }), filename);
}

function strokeOf(u, i) {
  const s = u.series[i].stroke;
  return typeof s === "function" ? s(u, i) : s || "#000";
}

/** Legend entries laid out in rows that fit `width`: [{x, y, label, stroke, dash}]. */
function legendLayout(ctx, u, width, ratio) {
  const entries = [];
  const gap = 18 * ratio;
  const swatch = 22 * ratio;
  const rowH = 20 * ratio;
  let x = 10 * ratio;
  let y = rowH / 2;
  u.series.forEach((s, i) => {
    if (i === 0 || s.show === false || !s.label) return;
    const w = swatch + 6 * ratio + ctx.measureText(s.label).width;
    if (x + w > width - 10 * ratio && x > 10 * ratio) {
      x = 10 * ratio;
      y += rowH;
    }
    entries.push({ x, y, label: s.label, stroke: strokeOf(u, i), dash: s.dash, swatch });
    x += w + gap;
  });
  return { entries, height: entries.length ? y + rowH / 2 : 0 };
}

/** A PNG Blob of the uPlot `u`: white background, `title` above, the legend below. */
export function plotPng(u, title = "") {
  const src = u.ctx.canvas;
  const ratio = src.width / Math.max(u.width, 1);
  const out = document.createElement("canvas");
  const ctx = out.getContext("2d");
  const font = `${13 * ratio}px system-ui, "Liberation Sans", sans-serif`;
  ctx.font = font;
  const legend = legendLayout(ctx, u, src.width, ratio);
  const titleH = title ? 26 * ratio : 0;
  out.width = src.width;
  out.height = Math.ceil(titleH + src.height + legend.height + 6 * ratio);
  ctx.fillStyle = "#fff";
  ctx.fillRect(0, 0, out.width, out.height);
  ctx.fillStyle = "#1c2430";
  ctx.textBaseline = "middle";
  if (title) {
    ctx.font = `600 ${15 * ratio}px system-ui, "Liberation Sans", sans-serif`;
    ctx.fillText(title, 10 * ratio, titleH / 2);
  }
  ctx.drawImage(src, 0, titleH);
  ctx.font = font;
  const top = titleH + src.height;
  for (const e of legend.entries) {
    ctx.strokeStyle = e.stroke;
    ctx.lineWidth = 2 * ratio;
    ctx.setLineDash((e.dash || []).map((d) => d * ratio));
    ctx.beginPath();
    ctx.moveTo(e.x, top + e.y);
    ctx.lineTo(e.x + e.swatch, top + e.y);
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.fillStyle = "#1c2430";
    ctx.fillText(e.label, e.x + e.swatch + 6 * ratio, top + e.y);
  }
  return new Promise((resolve, reject) => {
    out.toBlob((blob) => (blob ? resolve(blob) : reject(new Error("PNG export failed"))), "image/png");
  });
}

/**
 * Buttons "PNG" and "CSV" for a plot; `get()` returns {uplot, title, names, columns}.
 * `basename` (a string, or a function returning one) names the files.
 */
export function exportButtons(basename, title, get) {
  const name = () => (typeof basename === "function" ? basename() : basename);
  const bar = document.createElement("div");
  bar.className = "plot-tools";
  const png = document.createElement("button");
  png.type = "button";
  png.textContent = "Download PNG";
  png.dataset.export = "png";
  png.setAttribute("aria-label", `Download the plot “${title}” as PNG`);
  png.addEventListener("click", async () => {
    const { uplot, title: current } = get();
    downloadBlob(await plotPng(uplot, current), `${name()}.png`);
  });
  const csv = document.createElement("button");
  csv.type = "button";
  csv.textContent = "Download CSV";
  csv.dataset.export = "csv";
  csv.setAttribute("aria-label", `Download the data of “${title}” as CSV`);
  csv.addEventListener("click", () => {
    const { names, columns } = get();
    downloadCsv(names, columns, `${name()}.csv`);
  });
  bar.append(png, csv);
  return bar;
}
