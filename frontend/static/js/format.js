// Number, complex, matrix and warning rendering shared by the lab pages. ASCII minus signs, so
// numbers copy straight into MATLAB or Python.

const DASH = "—";

/** `x` with `sig` significant digits (exponent form when very large or small); "—" for null. */
export function num(x, sig = 5) {
  if (x == null || !Number.isFinite(x)) return DASH;
  if (x === 0) return "0";
  const a = Math.abs(x);
  if (a >= 1e6 || a < 1e-3) return x.toExponential(sig - 1).replace(/\.?0+e/, "e");
  return String(Number(x.toPrecision(sig)));
}

/** A complex number given as [re, im]: "-20 + 34.641j", "0.5488". */
export function complex(pair, sig = 5) {
  if (!Array.isArray(pair)) return DASH;
  const [re, im] = pair;
  if (im == null || Math.abs(im) < 1e-12 * Math.max(1, Math.abs(re ?? 0))) return num(re, sig);
  const sign = im < 0 ? "-" : "+";
  return `${num(re, sig)} ${sign} ${num(Math.abs(im), sig)}j`;
}

/** A list of complex numbers, one conjugate pair written once with ±. */
export function poles(pairs, sig = 5) {
  if (!Array.isArray(pairs) || pairs.length === 0) return DASH;
  const out = [];
  const used = new Set();
  pairs.forEach(([re, im], i) => {
    if (used.has(i)) return;
    const j = pairs.findIndex(([r2, i2], k) => k !== i && !used.has(k) && im && i2 === -im && r2 === re);
    if (j >= 0) {
      used.add(j);
      out.push(`${num(re, sig)} ± ${num(Math.abs(im), sig)}j`);
    } else {
      out.push(complex([re, im], sig));
    }
    used.add(i);
  });
  return out.join(", ");
}

/** A row vector as text: "[0.2398, -0.31331, 0.073512]". */
export function vector(values, sig = 5) {
  if (!Array.isArray(values)) return DASH;
  const flat = values.flat();
  return `[${flat.map((v) => num(v, sig)).join(", ")}]`;
}

/** A `<table class="matrix">` for a list of rows, labelled for screen readers. */
export function matrixTable(rows, label, sig = 5) {
  const table = document.createElement("table");
  table.className = "matrix";
  table.setAttribute("aria-label", label);
  for (const row of rows || []) {
    const tr = table.insertRow();
    for (const v of row) {
      const td = tr.insertCell();
      td.textContent = num(v, sig);
    }
  }
  return table;
}

/** Fill `list` (a <ul>) with warnings `{code, message}`; hide it when there are none. */
export function showWarnings(list, warnings) {
  const items = (warnings || []).map(({ code, message }) => {
    const li = document.createElement("li");
    li.dataset.code = code;
    li.textContent = message;
    return li;
  });
  list.replaceChildren(...items);
  list.hidden = items.length === 0;
}

/** "k = 8.34, ζ = 1, ωn = 40 rad/s (dead zone 0)" for a plant. */
export function plantText(plant, sig = 4) {
  if (!plant) return DASH;
  const dz = plant.deadzone ? `, dead zone ${num(plant.deadzone, sig)}` : "";
  return `k = ${num(plant.k, sig)}, ζ = ${num(plant.zeta, sig)}, ωn = ${num(plant.wn_rad_s, sig)} rad/s${dz}`;
}

export const PLANT_SOURCE = {
  request: "the model given on this page",
  team: "your team's saved model",
  paper: "the paper's model",
};
