// The "Groups and teams" card of a course's page: a section per lab group (and one for teams in
// no group), a tile per team with its members. The course's instructors add, rename and delete
// groups and teams and add and remove members; each refusal of the API (a full team, a student
// already in another team, a group that still has teams, a taken name) is shown beside the
// control it refuses. Everyone else sees the tiles, read-only. course.js draws the card again
// from the API after every change, keeping the focus and the open editors where they were.

import { api } from "./api.js";
import { el, personName } from "./people-ui.js";
import { editor, field, slotFor } from "./course-controls.js";

const $ = (id) => document.getElementById(id);
const byName = (a, b) => a.name.localeCompare(b.name, undefined, { numeric: true });

function memberItem(team, member, key, ctx, slot) {
  const item = el("li", { dataset: { username: member.username } }, el("span", { className: "member" }, personName(member)));
  if (!ctx.canEdit) return item;
  const remove = el("button", {
    type: "button",
    className: "icon-button",
    title: `Take ${member.username} out of ${team.name}`,
    attrs: { "aria-label": `Remove ${member.username} from ${team.name}` },
    dataset: { key: `${key}-remove-${member.id}` },
  }, "×");
  remove.addEventListener("click", () =>
    ctx.attempt(slot, remove, () => api(`${ctx.base}/teams/${team.id}/members/${member.id}`, { method: "DELETE" }), {
      done: `${member.username} is no longer in ${team.name}.`,
      focus: `${key}-title`,
    }),
  );
  item.append(remove);
  return item;
}

function addMemberForm(team, key, ctx) {
  const input = el("input", { id: `${key}-add`, maxLength: 64, autocomplete: "off", attrs: { list: "free-students" }, dataset: { key: `${key}-add` } });
  const slot = slotFor(`${key}-add`, input);
  const form = el("form", { className: "tile-form", noValidate: true },
    field("Add a student", input, slot),
    el("button", { type: "submit", dataset: { key: `${key}-add-button` }, attrs: { "aria-label": `Add to ${team.name}` } }, "Add"));
  form.addEventListener("submit", (event) => {
    event.preventDefault();
    const username = input.value.trim();
    if (!username) return ctx.refuse(slot, input, "Type the student's username.");
    ctx.attempt(slot, input, () => api(`${ctx.base}/teams/${team.id}/members`, { method: "POST", json: { username } }), {
      done: `${username} joined ${team.name}.`,
    });
  });
  return form;
}

function groupOptions(groups, selected) {
  return [el("option", { value: "" }, "No group"), ...groups.map((g) => el("option", { value: String(g.id), selected: g.id === selected }, g.name))];
}

function teamEditor(team, key, ctx) {
  const name = el("input", { id: `${key}-name`, value: team.name, maxLength: 64, autocomplete: "off", dataset: { key: `${key}-name` } });
  const nameSlot = slotFor(`${key}-name`, name);
  const rename = el("form", { className: "tile-form", noValidate: true }, field("Name", name, nameSlot),
    el("button", { type: "submit", dataset: { key: `${key}-rename` } }, "Rename"));
  rename.addEventListener("submit", (event) => {
    event.preventDefault();
    const value = name.value.trim();
    if (!value) return ctx.refuse(nameSlot, name, "Give the team a name.");
    ctx.attempt(nameSlot, name, () => api(`${ctx.base}/teams/${team.id}`, { method: "PATCH", json: { name: value } }), {
      done: `${team.name} is now called ${value}.`,
    });
  });
  const group = el("select", { id: `${key}-group`, dataset: { key: `${key}-group` } }, ...groupOptions(ctx.groups, team.group_id));
  const groupSlot = slotFor(`${key}-group`, group);
  const move = el("form", { className: "tile-form", noValidate: true }, field("Group", group, groupSlot),
    el("button", { type: "submit", dataset: { key: `${key}-move` }, attrs: { "aria-label": `Move ${team.name} to this group` } }, "Move"));
  move.addEventListener("submit", (event) => {
    event.preventDefault();
    const groupId = group.value ? Number(group.value) : null;
    const where = groupId ? `group ${ctx.groups.find((g) => g.id === groupId).name}` : "no group";
    ctx.attempt(groupSlot, group, () => api(`${ctx.base}/teams/${team.id}`, { method: "PATCH", json: { group_id: groupId } }), {
      done: `${team.name} is now in ${where}.`,
    });
  });
  const del = el("button", { type: "button", className: "cancel", dataset: { key: `${key}-delete` } }, "Delete team");
  const delSlot = slotFor(`${key}-delete`, del);
  del.addEventListener("click", () => {
    if (!window.confirm(`Delete ${team.name}? Its members stay on the class list, in no team.`)) return;
    ctx.attempt(delSlot, del, () => api(`${ctx.base}/teams/${team.id}`, { method: "DELETE" }), {
      done: `${team.name} deleted.`,
      focus: `group-${team.group_id ?? "none"}-title`,
    });
  });
  return editor(`${key}-edit`, `Edit ${team.name}`, addMemberForm(team, key, ctx), rename, move,
    el("div", { className: "tile-form" }, del, delSlot));
}

function teamTile(team, ctx) {
  const key = `team-${team.id}`;
  const count = team.members.length;
  const badge = el("span", { className: "badge", title: `${count} of at most ${team.max_members} members` }, `${count}/${team.max_members}`);
  if (count >= team.max_members) badge.dataset.state = "full";
  const slot = slotFor(`${key}-members`, null);
  const members = el("ul", { className: "members" }, ...team.members.map((m) => memberItem(team, m, key, ctx, slot)));
  if (!count) members.append(el("li", { className: "hint" }, "no members yet"));
  const tile = el("li", { className: "team-tile", dataset: { team: team.name, teamId: String(team.id) } },
    el("div", { className: "tile-head" }, el("h4", { tabIndex: -1, dataset: { key: `${key}-title` } }, team.name), badge), members, slot);
  tile.dataset.search = [team.name, ...team.members.flatMap((m) => [m.username, m.display_name])].join(" ").toLowerCase();
  if (ctx.canEdit) tile.append(teamEditor(team, key, ctx));
  return tile;
}

function groupEditor(group, key, ctx, listed) {
  const name = el("input", { id: `${key}-name`, value: group.name, maxLength: 32, autocomplete: "off", dataset: { key: `${key}-name` } });
  const nameSlot = slotFor(`${key}-name`, name);
  const rename = el("form", { className: "tile-form", noValidate: true }, field("Name", name, nameSlot),
    el("button", { type: "submit", dataset: { key: `${key}-rename` } }, "Rename"));
  rename.addEventListener("submit", (event) => {
    event.preventDefault();
    const value = name.value.trim();
    ctx.attempt(nameSlot, name, () => api(`${ctx.base}/groups/${group.id}`, { method: "PATCH", json: { name: value } }), {
      done: `Group ${group.name} is now called ${value}.`,
    });
  });
  const del = el("button", { type: "button", className: "cancel", dataset: { key: `${key}-delete` } }, "Delete group");
  const delSlot = slotFor(`${key}-delete`, del);
  del.addEventListener("click", () => {
    const who = listed ? ` Its ${listed} student(s) stay on the class list, in no group.` : "";
    if (!window.confirm(`Delete group ${group.name}?${who}`)) return;
    ctx.attempt(delSlot, del, () => api(`${ctx.base}/groups/${group.id}`, { method: "DELETE" }), {
      done: `Group ${group.name} deleted.`,
      focus: "group-name",
    });
  });
  return editor(`${key}-edit`, `Edit group ${group.name}`, rename, el("div", { className: "tile-form" }, del, delSlot));
}

function groupSection(group, teams, ctx) {
  const key = `group-${group ? group.id : "none"}`;
  const listed = ctx.students ? ctx.students.filter((s) => s.group_id === (group ? group.id : null)).length : null;
  const facts = `${teams.length} team${teams.length === 1 ? "" : "s"}` + (listed == null ? "" : ` · ${listed} student${listed === 1 ? "" : "s"}`);
  const title = el("h3", { id: `${key}-title`, tabIndex: -1, dataset: { key: `${key}-title` } }, group ? `Group ${group.name}` : "No group");
  const head = el("div", { className: "team-group-head" }, title, el("span", { className: "hint" }, facts));
  if (group && ctx.canEdit) head.append(groupEditor(group, key, ctx, listed));
  const body = teams.length
    ? el("ul", { className: "team-tiles" }, ...teams.map((t) => teamTile(t, ctx)))
    : el("p", { className: "hint" }, "No teams in this group yet.");
  return el("section", { className: "team-group", dataset: { group: group ? String(group.id) : "none" }, attrs: { "aria-labelledby": title.id } }, head, body);
}

function fillSelect(select, options) {
  const value = select.value;
  select.replaceChildren(...options);
  if ([...select.options].some((o) => o.value === value)) select.value = value;
}

/** Show only the chosen group's section and the tiles that match the search text. */
function applyFilter() {
  const shown = $("teams-show").value;
  const text = $("teams-find").value.trim().toLowerCase();
  for (const section of $("teams").querySelectorAll(".team-group")) {
    let visible = 0;
    for (const tile of section.querySelectorAll(".team-tile")) {
      tile.hidden = Boolean(text) && !tile.dataset.search.includes(text);
      visible += tile.hidden ? 0 : 1;
    }
    section.hidden = (shown && section.dataset.group !== shown) || (Boolean(text) && visible === 0);
  }
}

/** Wire the card; returns `draw({teams, groups, students})` (students: null for a student). */
export function setupTeams(ctx) {
  $("teams-show").addEventListener("change", applyFilter);
  $("teams-find").addEventListener("input", applyFilter);
  return function draw({ teams, groups, students }) {
    const sortedGroups = [...groups].sort(byName);
    const known = new Set(groups.map((g) => g.id));
    const sorted = [...teams].sort(byName);
    Object.assign(ctx, { groups: sortedGroups, students });
    const sections = sortedGroups
      .map((g) => groupSection(g, sorted.filter((t) => t.group_id === g.id), ctx))
      .filter((section, i) => ctx.canEdit || sorted.some((t) => t.group_id === sortedGroups[i].id));
    const loose = sorted.filter((t) => !known.has(t.group_id));
    if (loose.length) sections.push(groupSection(null, loose, ctx));
    $("teams").replaceChildren(...sections);
    $("teams-empty").hidden = teams.length > 0;
    $("teams-count").textContent = `${groups.length} group${groups.length === 1 ? "" : "s"} · ${teams.length} team${teams.length === 1 ? "" : "s"}`;
    fillSelect($("team-group"), groupOptions(sortedGroups, null));
    const showOptions = [el("option", { value: "" }, "All groups"), ...sortedGroups.map((g) => el("option", { value: String(g.id) }, `Group ${g.name}`))];
    if (loose.length) showOptions.push(el("option", { value: "none" }, "No group"));
    fillSelect($("teams-show"), showOptions);
    const free = (students || []).filter((s) => s.team_id == null);
    $("free-students").replaceChildren(...free.map((s) => el("option", { value: s.username, label: personName(s) })));
    applyFilter();
  };
}
