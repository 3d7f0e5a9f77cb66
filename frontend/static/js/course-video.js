// The camera-recording card of a course's page (GET/PUT /api/v1/courses/{id}/video): everyone in
// the course reads whether its runs' video is kept and for how many days (students should know
// when they are recorded); its instructors switch recording on or off and set the retention.
// Off by default; the API's refusal (422 naming the field, 409 when the server cannot record)
// is shown beside the form.

import { api } from "./api.js";
import { clearErrors, showError } from "./form-errors.js";

const $ = (id) => document.getElementById(id);

function summary(policy) {
  return policy.recording
    ? `Each run's camera video is kept with the run for ${policy.retention_days} days, for its team and the staff.`
    : "Runs' camera video is shown live only, not kept (recording is off).";
}

/** Show course `courseId`'s video policy; `role` "instructor" may change it. */
export async function setupVideo(courseId, role) {
  const url = `/api/v1/courses/${courseId}/video`;
  const form = $("video-form");
  const box = $("video-error");

  function draw(policy) {
    $("video-summary").textContent = summary(policy);
    $("video-recording").checked = policy.recording;
    $("video-retention").value = String(policy.retention_days);
    $("video-card").dataset.recording = String(policy.recording);
  }

  let policy;
  try {
    policy = await api(url);
  } catch {
    return; // not for this user: the card stays hidden
  }
  draw(policy);
  $("video-card").hidden = false;
  if (role !== "instructor") return;
  form.hidden = false;
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors(form, box);
    $("video-status").hidden = true;
    const body = {
      recording: $("video-recording").checked,
      retention_days: Number($("video-retention").value),
    };
    try {
      draw(await api(url, { method: "PUT", json: body }));
    } catch (err) {
      showError(form, box, err, { plain: true });
      return;
    }
    $("video-status").textContent = "Saved.";
    $("video-status").hidden = false;
  });
}
