// Paper eq. 1 simulated in the browser on a measured input, exact for the zero-order hold, so
// the Lab 1 sliders re-simulate while they are dragged (10 000 samples take well under 1 ms).
// Same convention as app/labs/model_sim.py: u[n] is held from t[n] to t[n+1], y[0] = 0, and
// the dead zone acts on the input: v = sign(u)·max(|u| − d, 0).
//
// State x = [θ, ω, ω'] with ω'' = −2ζωn·ω' − ωn²·ω + k·ωn²·v and θ' = ω; Φ and Γ come from
// the matrix exponential of [[A, B], [0, 0]]·Ts (scaling and squaring, Taylor series).

function matMul(a, b) {
  const n = a.length;
  const out = Array.from({ length: n }, () => new Array(n).fill(0));
  for (let i = 0; i < n; i++) {
    for (let k = 0; k < n; k++) {
      const aik = a[i][k];
      if (aik === 0) continue;
      for (let j = 0; j < n; j++) out[i][j] += aik * b[k][j];
    }
  }
  return out;
}

/** e^M for a small square matrix M (array of rows). */
export function expm(m) {
  const n = m.length;
  const norm = Math.max(...m.map((row) => row.reduce((s, v) => s + Math.abs(v), 0)));
  const squarings = norm > 0.5 ? Math.ceil(Math.log2(norm / 0.5)) : 0;
  const scale = 2 ** -squarings;
  const a = m.map((row) => row.map((v) => v * scale));
  let term = Array.from({ length: n }, (_, i) => Array.from({ length: n }, (_, j) => (i === j ? 1 : 0)));
  let sum = term.map((row) => row.slice());
  for (let k = 1; k <= 18; k++) {
    term = matMul(term, a).map((row) => row.map((v) => v / k));
    for (let i = 0; i < n; i++) for (let j = 0; j < n; j++) sum[i][j] += term[i][j];
  }
  for (let s = 0; s < squarings; s++) sum = matMul(sum, sum);
  return sum;
}

/** Φ (3×3) and Γ (3) of the plant {k, zeta, wn_rad_s} held over `tsS` seconds. */
export function discretize({ k, zeta, wn_rad_s: wn }, tsS) {
  const m = [
    [0, 1, 0, 0],
    [0, 0, 1, 0],
    [0, -wn * wn, -2 * zeta * wn, k * wn * wn],
    [0, 0, 0, 0],
  ].map((row) => row.map((v) => v * tsS));
  const e = expm(m);
  return { phi: e.slice(0, 3).map((row) => row.slice(0, 3)), gamma: e.slice(0, 3).map((row) => row[3]) };
}

/** The angle [deg] of the plant for the held input `u` every `tsS` s, plus `offsetDeg`. */
export function simulate(u, plant, tsS, offsetDeg = 0) {
  const { phi, gamma } = discretize(plant, tsS);
  const [p0, p1, p2] = phi;
  const d = plant.deadzone || 0;
  const y = new Float64Array(u.length);
  let x0 = 0;
  let x1 = 0;
  let x2 = 0;
  for (let n = 0; n < u.length; n++) {
    y[n] = x0 + offsetDeg;
    const raw = u[n];
    const v = d > 0 ? Math.sign(raw) * Math.max(Math.abs(raw) - d, 0) : raw;
    const n0 = p0[0] * x0 + p0[1] * x1 + p0[2] * x2 + gamma[0] * v;
    const n1 = p1[0] * x0 + p1[1] * x1 + p1[2] * x2 + gamma[1] * v;
    const n2 = p2[0] * x0 + p2[1] * x1 + p2[2] * x2 + gamma[2] * v;
    x0 = n0;
    x1 = n1;
    x2 = n2;
  }
  return y;
}

/** Root-mean-square difference of two equally long series [same unit]. */
export function rms(a, b) {
  let s = 0;
  let n = 0;
  for (let i = 0; i < a.length; i++) {
    const e = a[i] - b[i];
    if (Number.isFinite(e)) {
      s += e * e;
      n++;
    }
  }
  return n ? Math.sqrt(s / n) : NaN;
}
