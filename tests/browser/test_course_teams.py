"""Groups and teams edited on a course's page in Chromium, by its instructor, without a CSV:
groups created, renamed and deleted, teams created, renamed, filled and moved to another group,
a student moved from one team to another (with the keyboard too); every rule the API holds to
is shown beside the control it refused, and a reload shows what was changed."""

from __future__ import annotations

from typing import Any

import httpx
import pytest
from playwright.sync_api import Page, expect

from tests.browser.course_steps import group_section, open_editor, team_tile
from tests.browser.helpers import accessibility_problems, log_in
from tests.support.api import bearer
from tests.support.live import LiveServer

pytestmark = pytest.mark.browser
CLASS = b"""username,display_name
tu_ann,Ann Teams
tu_ben,Ben Teams
tu_cid,Cid Teams
tu_dora,Dora Teams
"""


def _course(base_url: str, headers: dict[str, str], code: str) -> int:
    """A new course with four students on its class list, in no group or team."""
    reply = httpx.post(
        f"{base_url}/api/v1/courses", json={"code": code, "title": "Teams page"}, headers=headers
    )
    assert reply.status_code == 201, reply.text
    course_id: int = reply.json()["id"]
    imported = httpx.post(
        f"{base_url}/api/v1/courses/{course_id}/import",
        content=CLASS,
        headers={**headers, "Content-Type": "text/csv"},
    )
    assert imported.status_code == 200, imported.text
    return course_id


def _get(base_url: str, headers: dict[str, str], path: str) -> Any:
    reply = httpx.get(f"{base_url}{path}", headers=headers)
    assert reply.status_code == 200, reply.text
    return reply.json()


def _add_group(page: Page, name: str) -> None:
    page.locator("#group-name").fill(name)
    page.locator("#group-add").click()


def _add_team(page: Page, name: str, group: str, members: str) -> None:
    page.locator("#team-name").fill(name)
    page.locator("#team-group").select_option(label=group)
    page.locator("#team-members").fill(members)
    page.locator("#team-add").click()
    expect(team_tile(page, name)).to_be_visible()


def _make_groups(page: Page) -> None:
    """Groups A, B and X; a bad and a taken name are refused beside the field; B renamed C."""
    _add_group(page, "A/B")
    expect(page.locator("#group-name-error")).to_have_text(
        "a group name is 1 to 32 letters, digits, spaces, _ . or -, and starts with a letter "
        "or digit"
    )
    expect(page.locator("#group-name")).to_have_attribute("aria-invalid", "true")
    for name in ("A", "B", "X"):
        _add_group(page, name)
        expect(page.locator("#teams-status")).to_have_text(f"Group {name} added.")
    expect(page.locator("#group-name-error")).to_be_hidden()
    _add_group(page, "A")
    expect(page.locator("#group-name-error")).to_contain_text("already has a group 'A'")

    editor = open_editor(page, "Edit group B")
    editor.get_by_label("Name").fill("C")
    editor.get_by_role("button", name="Rename").click()
    expect(page.locator("#teams-status")).to_have_text("Group B is now called C.")
    expect(page.get_by_role("heading", name="Group C")).to_be_visible()
    expect(page.get_by_role("heading", name="Group B")).to_have_count(0)


def _make_teams(page: Page) -> None:
    """Teams 1 and 2 in A (three students), Team 3 in C; a taken member is refused."""
    _add_team(page, "Team 1", "A", "tu_ann, tu_ben")
    _add_team(page, "Team 2", "A", "tu_cid")
    page.locator("#team-name").fill("Team 4")
    page.locator("#team-members").fill("tu_ann")
    page.locator("#team-add").click()
    expect(page.locator("#team-form-error")).to_have_text(
        "tu_ann is already in Team 1 of this course"
    )
    page.locator("#team-members").fill("tu_dora, nobody_here")
    page.locator("#team-add").click()
    expect(page.locator("#team-members-error")).to_have_text("no user 'nobody_here'")
    expect(page.locator("#team-members")).to_have_attribute("aria-invalid", "true")
    expect(page.locator("#team-form-error")).to_be_hidden()
    _add_team(page, "Team 3", "C", "")
    expect(team_tile(page, "Team 1")).to_contain_text("Ann Teams (tu_ann)")
    expect(team_tile(page, "Team 1").locator(".badge")).to_have_text("2/2")
    expect(group_section(page, "Group A").locator(".team-tile")).to_have_count(2)
    expect(group_section(page, "Group C").locator(".team-tile")).to_have_count(1)


def _delete_groups(page: Page) -> None:
    """A group with teams is refused (the reason beside its button); an empty one goes."""
    page.on("dialog", lambda dialog: dialog.accept())
    editor = open_editor(page, "Edit group A")
    editor.get_by_role("button", name="Delete group").click()
    expect(editor.locator(".field-error").last).to_have_text(
        "group A has 2 team(s): move or delete them first"
    )
    expect(group_section(page, "Group A")).to_be_visible()
    open_editor(page, "Edit group X").get_by_role("button", name="Delete group").click()
    expect(page.locator("#teams-status")).to_have_text("Group X deleted.")
    expect(page.get_by_role("heading", name="Group X")).to_have_count(0)


def _move_students(page: Page) -> None:
    """tu_ann moves from Team 1 to Team 2 (with the keyboard); tu_ben cannot follow into the
    full team, nor be added to it from its tile: each reason beside its control."""
    select = page.locator("#move-" + _student_id(page, "tu_ann"))
    select.focus()
    page.keyboard.press("ArrowDown")
    expect(select.locator("option:checked")).to_have_text("Team 2 (A) · 1/2")
    page.keyboard.press("Tab")
    expect(page.get_by_role("button", name="Move tu_ann", exact=True)).to_be_focused()
    page.keyboard.press("Enter")
    expect(page.locator("#students-status")).to_have_text("tu_ann is now in Team 2.")
    expect(team_tile(page, "Team 2")).to_contain_text("Ann Teams (tu_ann)")
    expect(team_tile(page, "Team 1")).not_to_contain_text("tu_ann")
    expect(page.get_by_role("button", name="Move tu_ann", exact=True)).to_be_focused()
    expect(page.locator('#students tr[data-username="tu_ann"]')).to_contain_text("A")

    ben = page.locator("#move-" + _student_id(page, "tu_ben"))
    ben.select_option(label="Team 2 (A) · full")
    page.get_by_role("button", name="Move tu_ben", exact=True).click()
    slot = page.locator(f"#{ben.get_attribute('id')}-error")
    expect(slot).to_have_text("Team 2 already has 2 members (at most 2)")
    expect(ben).to_have_attribute("aria-invalid", "true")
    expect(ben.locator("option:checked")).to_have_text("Team 1 (A) · 1/2")

    tile = team_tile(page, "Team 2")
    open_editor(page, "Edit Team 2")
    tile.get_by_label("Add a student").fill("tu_ben")
    tile.get_by_role("button", name="Add to Team 2").click()
    expect(tile.get_by_role("alert").filter(has_text="already")).to_have_text(
        "tu_ben is already in Team 1 of this course"
    )
    tile.get_by_role("button", name="Remove tu_cid from Team 2").click()
    expect(page.locator("#teams-status")).to_have_text("tu_cid is no longer in Team 2.")
    expect(team_tile(page, "Team 2").get_by_role("heading", name="Team 2")).to_be_focused()
    expect(team_tile(page, "Team 2").locator("details.editor")).to_have_attribute("open", "")


def _edit_teams(page: Page) -> None:
    """Team 3 renamed Team 9 (a taken name is refused beside the name field), then moved from
    group C to group A."""
    editor = open_editor(page, "Edit Team 3")
    editor.get_by_label("Name").fill("Team 1")
    editor.get_by_role("button", name="Rename").click()
    expect(editor.get_by_role("alert").first).to_have_text(
        "course TEAMS-UI already has a team 'Team 1'"
    )
    editor.get_by_label("Name").fill("Team 9")
    editor.get_by_role("button", name="Rename").click()
    expect(page.locator("#teams-status")).to_have_text("Team 3 is now called Team 9.")
    expect(team_tile(page, "Team 9")).to_be_visible()
    editor = open_editor(page, "Edit Team 9")
    editor.get_by_label("Group", exact=True).select_option(label="A")
    editor.get_by_role("button", name="Move Team 9 to this group").click()
    expect(page.locator("#teams-status")).to_have_text("Team 9 is now in group A.")
    expect(group_section(page, "Group A").locator(".team-tile")).to_have_count(3)
    expect(group_section(page, "Group C")).to_contain_text("No teams in this group yet.")


def _student_id(page: Page, username: str) -> str:
    row = page.locator(f'#students tr[data-username="{username}"]')
    select_id = row.locator("select").get_attribute("id")
    assert select_id is not None
    return select_id.removeprefix("move-")


def test_an_instructor_edits_groups_and_teams_in_the_browser(
    page: Page, live_server: LiveServer
) -> None:
    """Groups, teams and moves through the page alone; the refusals in words beside their
    controls; after a reload, the page and the API agree on what was changed."""
    url = live_server.base_url
    headers = bearer(url, "instructor", "instructor")
    course_id = _course(url, headers, "TEAMS-UI")
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    log_in(page, "instructor", "instructor", then=f"/courses/{course_id}")
    expect(page.locator("#students tbody tr")).to_have_count(4)
    expect(page.locator("#teams-empty")).to_be_visible()

    _make_groups(page)
    _make_teams(page)
    _delete_groups(page)
    _move_students(page)
    _edit_teams(page)

    errors.clear()  # the refusals above were logged as failed requests; a plain load has none
    page.reload()
    expect(page.locator("#teams-count")).to_have_text("2 groups · 3 teams")
    expect(group_section(page, "Group A").locator(".team-tile")).to_have_count(3)
    expect(team_tile(page, "Team 1").locator(".members li span")).to_have_text(
        ["Ben Teams (tu_ben)"]
    )
    expect(team_tile(page, "Team 2").locator(".members li span")).to_have_text(
        ["Ann Teams (tu_ann)"]
    )
    expect(group_section(page, "Group C").locator(".team-tile")).to_have_count(0)
    expect(team_tile(page, "Team 9")).to_contain_text("no members yet")
    assert accessibility_problems(page) == []
    assert errors == []

    teams = _get(url, headers, f"/api/v1/courses/{course_id}/teams")
    assert {(t["name"], t["group"]): [m["username"] for m in t["members"]] for t in teams} == {
        ("Team 1", "A"): ["tu_ben"],
        ("Team 2", "A"): ["tu_ann"],
        ("Team 9", "A"): [],
    }
    groups = _get(url, headers, f"/api/v1/courses/{course_id}/groups")
    assert [g["name"] for g in groups] == ["A", "C"]


def test_teams_are_found_by_group_or_name(page: Page, live_server: LiveServer) -> None:
    """The filter shows one group's section, or the tiles naming a student; the class list
    shows the students without a team."""
    url = live_server.base_url
    headers = bearer(url, "instructor", "instructor")
    course_id = _course(url, headers, "TEAMS-FIND")
    base = f"{url}/api/v1/courses/{course_id}"
    for name in ("A", "B"):
        group = httpx.post(f"{base}/groups", json={"name": name}, headers=headers).json()
        body = {
            "name": f"Team {name}",
            "group_id": group["id"],
            "members": [f"tu_{'ann' if name == 'A' else 'ben'}"],
        }
        assert httpx.post(f"{base}/teams", json=body, headers=headers).status_code == 201
    log_in(page, "instructor", "instructor", then=f"/courses/{course_id}")
    expect(page.locator("#teams .team-tile")).to_have_count(2)
    page.get_by_label("Show").select_option(label="Group B")
    expect(page.locator("#teams .team-tile:visible")).to_have_count(1)
    expect(team_tile(page, "Team B")).to_be_visible()
    page.get_by_label("Show").select_option(label="All groups")
    page.get_by_label("Find a team or student").fill("ann teams")
    expect(page.locator("#teams .team-tile:visible")).to_have_count(1)
    expect(team_tile(page, "Team A")).to_be_visible()
    page.get_by_label("Only students without a team").check()
    expect(page.locator("#students tbody tr:visible")).to_have_count(2)
    expect(page.locator("#students-count")).to_have_text("2 of 4 students")
    page.get_by_label("Find a student").fill("dora")
    expect(page.locator("#students tbody tr:visible")).to_have_count(1)
    expect(page.locator('#students tr[data-username="tu_dora"]')).to_be_visible()


def test_an_assistant_sees_the_teams_but_cannot_edit_them(page: Page) -> None:
    """The demo course as its assistant: tiles and the class list, no editor, form or select."""
    log_in(page, "assistant", "assistant", then="/courses")
    page.get_by_role("link", name="CTRL3 · Control Engineering 3 (demo)").click()
    expect(team_tile(page, "Team 1")).to_contain_text("student1")
    expect(page.locator("#students tbody tr").first).to_be_visible()
    expect(page.locator("#team-forms")).to_be_hidden()
    expect(page.locator("#teams details.editor")).to_have_count(0)
    expect(page.locator("#teams .icon-button")).to_have_count(0)
    expect(page.locator("#students select")).to_have_count(0)
    assert accessibility_problems(page) == []


def test_a_student_sees_their_team_alone(page: Page) -> None:
    """No filter, no course-wide count, no editor: the student's own team under "Your team"."""
    log_in(page, "student1", "student", then="/courses")
    page.get_by_role("link", name="CTRL3 · Control Engineering 3 (demo)").click()
    expect(page.get_by_role("heading", name="Your team")).to_be_visible()
    expect(team_tile(page, "Team 1")).to_contain_text("student2")
    expect(page.locator("#teams-filter")).to_be_hidden()
    expect(page.locator("#teams-count")).to_be_hidden()
    expect(page.locator("#teams details.editor")).to_have_count(0)
    assert accessibility_problems(page) == []
