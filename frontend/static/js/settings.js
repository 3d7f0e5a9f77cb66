// The settings page: the user's API tokens (create: shown once with a curl example; revoke)
// and a password change.

import { api } from "./api.js";
import { clearErrors, showError } from "./form-errors.js";
import { button, cell, copyText, when } from "./people-ui.js";

const $ = (id) => document.getElementById(id);

function row(token) {
  const tr = document.createElement("tr");
  tr.dataset.tokenId = String(token.id);
  const state = token.revoked_at ? "revoked" : "active";
  tr.dataset.state = state;
  const badge = document.createElement("span");
  badge.className = `status ${token.revoked_at ? "status-cancelled" : "status-idle"}`;
  badge.textContent = state;
  const revoke = token.revoked_at ? "" : button("Revoke", () => revokeToken(token), "cancel");
  tr.append(
    cell(token.name || "–", "name"),
    cell(token.prefix + "…"),
    cell(when(token.created_at)),
    cell(when(token.last_used_at)),
    cell(badge),
    cell(revoke || document.createTextNode("")),
  );
  return tr;
}

async function loadTokens() {
  try {
    const tokens = await api("/api/v1/auth/tokens");
    $("tokens").tBodies[0].replaceChildren(...tokens.map(row));
    $("tokens-empty").hidden = tokens.length > 0;
    $("token-error").hidden = true;
  } catch (err) {
    $("token-error").textContent = `Cannot load your tokens: ${err.message}`;
    $("token-error").hidden = false;
  }
}

async function revokeToken(token) {
  if (!window.confirm(`Revoke the token "${token.name}"? Scripts using it stop working at once.`)) return;
  try {
    await api(`/api/v1/auth/tokens/${token.id}/revoke`, { method: "POST" });
  } catch (err) {
    $("token-error").textContent = `Cannot revoke: ${err.message}`;
    $("token-error").hidden = false;
  }
  await loadTokens();
}

function showSecret(secret) {
  $("token-secret").textContent = secret;
  $("token-copied").textContent = "";
  $("token-curl").textContent = `curl -H "Authorization: Bearer ${secret}" ${location.origin}/api/v1/me`;
  $("token-new").hidden = false;
}

$("token-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const form = event.currentTarget;
  clearErrors(form, $("token-error"));
  const name = $("token-name").value.trim();
  try {
    const made = await api("/api/v1/auth/tokens", { method: "POST", json: { name } });
    showSecret(made.token);
    form.reset();
  } catch (err) {
    showError(form, $("token-error"), err);
  }
  await loadTokens();
});

$("token-copy").addEventListener("click", () =>
  copyText($("token-secret").textContent, $("token-copied"), $("token-secret")),
);

$("password-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const form = event.currentTarget;
  clearErrors(form, $("password-error"));
  $("password-done").hidden = true;
  const body = { current_password: $("current-password").value, new_password: $("new-password").value };
  try {
    await api("/api/v1/auth/password", { method: "POST", json: body });
    form.reset();
    $("password-done").hidden = false;
  } catch (err) {
    showError(form, $("password-error"), err);
  }
});

loadTokens();
