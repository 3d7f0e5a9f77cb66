// The team's saved model (GET /api/v1/models/team/current), described for the lab pages.
// "None saved yet" and "no team" are ordinary answers there (200 with nulls), so a normal page
// load logs no failed request.

import { api } from "./api.js";
import { plantText } from "./format.js";

const SOURCE = { fit: "a fit", manual: "trial and error" };

/** The current model; null when the team has none, undefined without a team (an instructor,
 * who would name the team, or a student in no team yet). */
export async function fetchTeamModel() {
  const { team_id: team, model } = await api("/api/v1/models/team/current");
  return team == null ? undefined : model;
}

/** "k = 8.3, ζ = 1, ωn = 40 rad/s — model #3, from a fit of run #12, 10:02:11". */
export function describeTeamModel(model) {
  const paper = "the paper's model is used (k = 8.34, ζ = 1, ωn = 40 rad/s)";
  if (model === undefined) return `you have no team: ${paper}`;
  if (!model) return `none saved yet: ${paper}`;
  const from = SOURCE[model.source] || model.source;
  const run = model.source_run_id ? ` of run #${model.source_run_id}` : "";
  const when = new Date(model.created_at);
  const at = Number.isNaN(when.getTime()) ? "" : `, ${when.toLocaleString()}`;
  return `${plantText(model.plant)} — model #${model.id}, from ${from}${run}${at}`;
}
