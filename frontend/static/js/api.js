// Same-origin JSON API helper: cookie session + the X-CSRF-Token header on unsafe methods,
// and error responses turned into readable messages (ApiError).

const SAFE = new Set(["GET", "HEAD", "OPTIONS"]);

export function csrfToken() {
  const meta = document.querySelector('meta[name="csrf-token"]');
  return meta ? meta.content : "";
}

export class ApiError extends Error {
  /** @param {number} status  @param {string} message  @param {{field: string, msg: string}[]} fields */
  constructor(status, message, fields = []) {
    super(message);
    this.name = "ApiError";
    this.status = status;
    this.fields = fields; // per-field problems of a 422, field as a dotted path ("reference.amplitude")
  }
}

/** "body.reference.amplitude" style locations → "reference.amplitude" ("" for the whole body). */
export function fieldOf(loc) {
  const parts = Array.isArray(loc) ? loc.slice() : [];
  if (parts[0] === "body" || parts[0] === "query" || parts[0] === "path") parts.shift();
  // Pydantic puts the discriminator's value in the location of a tagged union ("pulse").
  return parts.filter((p) => typeof p === "string" || typeof p === "number").join(".");
}

async function errorFrom(response) {
  let body = null;
  try {
    body = await response.json();
  } catch {
    body = null;
  }
  return Object.assign(describe(response, body), { body }); // body: e.g. a 409's details
}

function describe(response, body) {
  const detail = body && body.detail;
  if (Array.isArray(detail)) {
    const fields = detail.map((d) => ({ field: fieldOf(d.loc), msg: String(d.msg ?? "invalid") }));
    const text = fields.map((f) => (f.field ? `${f.field}: ${f.msg}` : f.msg)).join("; ");
    return new ApiError(response.status, text || "invalid input", fields);
  }
  if (typeof detail === "string" && detail) return new ApiError(response.status, detail);
  if (response.status === 401) return new ApiError(401, "your session has ended: log in again");
  return new ApiError(response.status, `${response.status} ${response.statusText || "error"}`);
}

/**
 * fetch(path) and return the parsed JSON (or null for 204).
 * @param {string} path
 * @param {{method?: string, json?: unknown, signal?: AbortSignal}} [options]
 */
export async function api(path, { method = "GET", json, signal } = {}) {
  const headers = { Accept: "application/json" };
  if (!SAFE.has(method)) headers["X-CSRF-Token"] = csrfToken();
  let body;
  if (json !== undefined) {
    headers["Content-Type"] = "application/json";
    body = JSON.stringify(json);
  }
  let response;
  try {
    response = await fetch(path, { method, headers, body, signal, credentials: "same-origin" });
  } catch (err) {
    if (err && err.name === "AbortError") throw err;
    throw new ApiError(0, "cannot reach the server: check your connection");
  }
  if (!response.ok) throw await errorFrom(response);
  if (response.status === 204) return null;
  return response.json();
}

/** ws:// or wss:// URL for a same-origin websocket path. */
export function wsUrl(path) {
  const scheme = location.protocol === "https:" ? "wss:" : "ws:";
  return `${scheme}//${location.host}${path}`;
}
