// The motor's wheel, turned by the measured angle: a remote student cannot see the motor.
// An SVG whose rotor group carries transform="rotate(y_deg)" and data-angle-deg; updates are
// coalesced to one per animation frame.

const NS = "http://www.w3.org/2000/svg";

function svg(tag, attrs, parent) {
  const el = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, String(v));
  if (parent) parent.append(el);
  return el;
}

function build(target, label) {
  const root = svg("svg", { viewBox: "-60 -60 120 120", class: "wheel-svg", role: "img" });
  root.setAttribute("aria-label", label);
  const rotor = svg("g", { class: "wheel-rotor", transform: "rotate(0)", "data-angle-deg": "0" }, root);
  svg("circle", { r: 54, class: "wheel-tyre" }, rotor);
  svg("circle", { r: 40, class: "wheel-rim" }, rotor);
  for (let i = 0; i < 6; i++) {
    const a = (i * Math.PI) / 3;
    svg("line", { x1: 0, y1: 0, x2: 38 * Math.cos(a), y2: 38 * Math.sin(a), class: "wheel-spoke" }, rotor);
  }
  svg("circle", { r: 9, class: "wheel-hub" }, rotor);
  svg("circle", { cx: 0, cy: -47, r: 5, class: "wheel-mark" }, rotor);
  svg("path", { d: "M -6 -60 L 6 -60 L 0 -51 Z", class: "wheel-pointer" }, root);
  const readout = document.createElement("p");
  readout.className = "wheel-readout";
  readout.innerHTML = '<span class="wheel-angle">0</span>° <span class="wheel-turns"></span>';
  target.replaceChildren(root, readout);
  return { root, rotor, angle: readout.querySelector(".wheel-angle"), turns: readout.querySelector(".wheel-turns") };
}

export class Wheel {
  /** @param {HTMLElement} target  @param {{label?: string}} [options] */
  constructor(target, { label = "The motor's wheel, turned by the measured angle" } = {}) {
    this.label = label;
    this.parts = build(target, label);
    this.angleDeg = 0;
    this.raf = 0;
  }

  /** Turn to `angleDeg` (non-finite values are ignored). */
  set(angleDeg) {
    if (!Number.isFinite(angleDeg)) return;
    this.angleDeg = angleDeg;
    if (!this.raf) this.raf = requestAnimationFrame(() => this.draw());
  }

  draw() {
    this.raf = 0;
    const a = Math.round(this.angleDeg * 10) / 10;
    this.parts.rotor.setAttribute("transform", `rotate(${a})`);
    this.parts.rotor.setAttribute("data-angle-deg", String(a));
    this.parts.angle.textContent = String(Math.round(a));
    const turns = a / 360;
    this.parts.turns.textContent = Math.abs(turns) >= 1 ? `(${turns.toFixed(2)} turns)` : "";
  }

  /** Say the final angle to assistive technology (not on every frame). */
  announce() {
    this.parts.root.setAttribute("aria-label", `${this.label}: ${Math.round(this.angleDeg)}°`);
  }
}

/** The last finite value of `values[0..length)`, or NaN. */
export function lastFinite(values, length = values.length) {
  for (let i = length - 1; i >= 0; i--) if (Number.isFinite(values[i])) return values[i];
  return NaN;
}
