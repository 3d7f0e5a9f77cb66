// Autosave of a worksheet. Every edit goes into a pending map kept in localStorage (nothing
// typed is lost when the tab closes or the connection drops); debounced saves send it with, per
// question, the revision at which the page last saw the server's value (`seen`); failed sends
// are retried with a backoff, and at once when the browser is back online. A 409 naming
// questions a partner changed is handed to the page, which shows both versions; the other
// questions of that save go again. States: saved | saving | offline | error | conflict | locked.

import { api, ApiError } from "./api.js";

const DEBOUNCE_MS = 700;
const RETRY_MS = [1000, 2000, 4000, 8000, 15000];
const same = (a, b) => JSON.stringify(a) === JSON.stringify(b);

function randomId() {
  return crypto.randomUUID ? crypto.randomUUID() : `p${Date.now()}${Math.random().toString(16).slice(2)}`;
}

export class Autosave {
  /**
   * @param {{worksheetId: number, revision: number, onState: Function, onSaved: Function,
   *          onConflict: Function, onInvalid: Function}} options
   */
  constructor({ worksheetId, revision, onState, onSaved, onConflict, onInvalid }) {
    this.url = `/api/v1/worksheets/${worksheetId}/answers`;
    this.key = `nxtlab.worksheet.${worksheetId}.pending`;
    this.handlers = { onState, onSaved, onConflict, onInvalid };
    this.pending = new Map(); // question key → value not yet acknowledged by the server
    this.seen = new Map(); // question key → revision at which the page showed the server's value
    this.conflicted = new Set(); // shown side by side; not sent until the student chooses
    this.base = revision;
    this.clientId = randomId();
    this.timer = 0;
    this.inflight = null;
    this.failures = 0;
    this.locked = false;
    this.restore();
    window.addEventListener("online", () => this.flush());
  }

  /** Pending edits that an earlier visit of this worksheet left in localStorage. */
  restore() {
    let stored = null;
    try {
      stored = JSON.parse(localStorage.getItem(this.key) || "null");
    } catch {
      stored = null;
    }
    if (!stored || typeof stored.values !== "object") return;
    this.clientId = stored.clientId || this.clientId;
    for (const [k, v] of Object.entries(stored.values)) this.pending.set(k, v);
    for (const [k, r] of Object.entries(stored.seen || {})) this.seen.set(k, r);
  }

  persist() {
    if (this.pending.size === 0) {
      localStorage.removeItem(this.key);
      return;
    }
    const seen = Object.fromEntries([...this.pending.keys()].map((k) => [k, this.baseOf(k)]));
    const values = Object.fromEntries(this.pending);
    localStorage.setItem(this.key, JSON.stringify({ clientId: this.clientId, values, seen }));
  }

  baseOf(key) {
    return this.seen.has(key) ? this.seen.get(key) : this.base;
  }

  /** The values not yet acknowledged, by question key. */
  unsaved() {
    return new Map(this.pending);
  }

  /** The page now shows the server's values of `keys` as of `revision`. */
  observe(keys, revision) {
    for (const k of keys) if (!this.pending.has(k)) this.seen.set(k, revision);
  }

  state(name) {
    this.handlers.onState(name, this.pending.size);
  }

  /** Record an edit of `key` and save soon. */
  edit(key, value) {
    if (this.locked) return;
    if (!this.seen.has(key)) this.seen.set(key, this.base);
    this.pending.set(key, value);
    this.conflicted.delete(key);
    this.persist();
    clearTimeout(this.timer);
    this.state(navigator.onLine === false ? "offline" : "saving");
    this.timer = setTimeout(() => this.flush(), DEBOUNCE_MS);
  }

  /** Resolve a conflict: keep this page's value (sent again) or take the partner's. */
  resolve(key, keepMine, revision) {
    this.conflicted.delete(key);
    this.seen.set(key, revision);
    if (!keepMine) this.pending.delete(key);
    this.persist();
    return this.flush();
  }

  sendable() {
    return [...this.pending].filter(([k]) => !this.conflicted.has(k));
  }

  /** Send what is pending now; resolves when the server has it or the send failed. */
  async flush() {
    if (this.inflight) return this.inflight;
    const batch = this.sendable();
    if (this.locked || batch.length === 0) {
      if (!this.locked) this.state(this.conflicted.size ? "conflict" : "saved");
      return null;
    }
    clearTimeout(this.timer);
    this.state("saving");
    this.inflight = this.send(batch).finally(() => {
      this.inflight = null;
    });
    const result = await this.inflight;
    if (!this.locked && this.failures === 0 && this.sendable().length) return this.flush();
    return result;
  }

  async send(batch) {
    const bases = Object.fromEntries(batch.map(([k]) => [k, this.baseOf(k)]));
    const body = {
      base_revision: this.base,
      bases,
      client_id: this.clientId,
      answers: Object.fromEntries(batch),
    };
    try {
      const ws = await api(this.url, { method: "PUT", json: body });
      for (const [k, v] of batch) {
        this.seen.set(k, ws.revision);
        if (same(this.pending.get(k), v)) this.pending.delete(k);
      }
      this.failures = 0;
      this.persist();
      this.handlers.onSaved(ws);
      this.state(this.conflicted.size ? "conflict" : this.pending.size ? "saving" : "saved");
      return ws;
    } catch (err) {
      return this.failed(err, batch);
    }
  }

  failed(err, batch) {
    if (!(err instanceof ApiError) || err.status === 0 || err.status >= 500) {
      this.failures += 1;
      this.state("offline");
      const wait = RETRY_MS[Math.min(this.failures - 1, RETRY_MS.length - 1)];
      this.timer = setTimeout(() => this.flush(), wait);
      return null;
    }
    this.failures = 0;
    if (err.status === 409 && err.body && Array.isArray(err.body.conflicts)) {
      for (const c of err.body.conflicts) this.conflicted.add(c.key);
      this.state("conflict");
      this.handlers.onConflict(err.body.conflicts, err.body.revision);
      return null;
    }
    if (err.status === 409) {
      this.locked = true;
      this.state("locked");
      return null;
    }
    if (err.status === 422) {
      const bad = err.fields.map((f) => f.field.replace(/^answers\./, ""));
      const named = batch.filter(([k]) => bad.includes(k));
      for (const [k] of named.length ? named : batch) this.pending.delete(k);
      this.persist();
      this.handlers.onInvalid(err);
      return null;
    }
    this.state("error");
    return null;
  }
}
