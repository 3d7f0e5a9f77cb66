// The lab staff's LTI page: registered platforms (list, register, remove) and the rotation of
// the tool's signing key, all through /api/v1/lti.

import { api } from "./api.js";
import { clearErrors, showError } from "./form-errors.js";
import { button, cell } from "./people-ui.js";

const $ = (id) => document.getElementById(id);

function row(platform) {
  const tr = document.createElement("tr");
  tr.dataset.platformId = String(platform.id);
  tr.append(
    cell(platform.name, "name"),
    cell(platform.issuer),
    cell(platform.client_id),
    cell(platform.deployment_ids.join(", ")),
    cell(button("Remove", () => removePlatform(platform), "cancel")),
  );
  return tr;
}

async function loadPlatforms() {
  try {
    const platforms = await api("/api/v1/lti/platforms");
    $("platforms").tBodies[0].replaceChildren(...platforms.map(row));
    $("platforms-empty").hidden = platforms.length > 0;
    $("platforms-error").hidden = true;
  } catch (err) {
    $("platforms-error").textContent = `Cannot load the platforms: ${err.message}`;
    $("platforms-error").hidden = false;
  }
}

async function removePlatform(platform) {
  if (!window.confirm(`Remove ${platform.name}? Its launches are refused from now on.`)) return;
  try {
    await api(`/api/v1/lti/platforms/${platform.id}`, { method: "DELETE" });
  } catch (err) {
    $("platforms-error").textContent = `Cannot remove: ${err.message}`;
    $("platforms-error").hidden = false;
  }
  await loadPlatforms();
}

$("platform-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const form = event.currentTarget;
  clearErrors(form, $("platform-error"));
  const values = Object.fromEntries(new FormData(form));
  values.deployment_ids = String(values.deployment_ids || "")
    .split(",")
    .map((id) => id.trim())
    .filter(Boolean);
  try {
    await api("/api/v1/lti/platforms", { method: "POST", json: values });
    form.reset();
    await loadPlatforms();
  } catch (err) {
    showError(form, $("platform-error"), err, { plain: true });
  }
});

$("key-rotate").addEventListener("click", async () => {
  if (!window.confirm("Sign with a new key from now on? The old one stays published for 7 days.")) return;
  try {
    const rotated = await api("/api/v1/lti/keys/rotate", { method: "POST" });
    $("key-id").textContent = rotated.key_id;
    $("key-status").textContent = "Rotated.";
  } catch (err) {
    $("key-status").textContent = `Cannot rotate: ${err.message}`;
  }
});

loadPlatforms();
