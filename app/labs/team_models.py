"""Team models in the database, and the plant a design uses when the request gives none.

Kept apart from :mod:`app.labs.service` so that :mod:`app.runs.service` can use it (state-space
runs default to the team's model) without an import cycle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.errors import Forbidden, InvalidInput, NotFound
from app.courses.models import Team
from app.courses.service import team_ids_for
from app.labs.controller_schemas import PlantIn, PlantSource
from app.labs.models import ModelSource, TeamModel
from app.labs.plant import PlantModel
from app.users.models import User


@dataclass(frozen=True)
class ResolvedPlant:
    """The plant a computation uses and where it came from (``team_model_id`` for a team's)."""

    model: PlantModel
    source: PlantSource
    team_model_id: int | None = None


def own_team(db: Session, *, user: User, team_id: int | None) -> int | None:
    """``team_id`` checked against the caller's teams, or the caller's first team.

    Staff may name any team and have none by default (None). ``Forbidden`` for a student
    naming a team they are not in.
    """
    if user.is_staff:
        if team_id is not None and db.get(Team, team_id) is None:
            raise InvalidInput(f"no team with id {team_id}", field="team_id")
        return team_id
    teams = team_ids_for(db, user=user)
    if team_id is not None and team_id not in teams:
        raise Forbidden("you are not a member of that team")
    return team_id if team_id is not None else (teams[0] if teams else None)


def required_team(db: Session, *, user: User, team_id: int | None) -> int:
    """:func:`own_team`, which must exist: ``InvalidInput`` (field ``team_id``) otherwise."""
    team = own_team(db, user=user, team_id=team_id)
    if team is None:
        who = "instructors must name the team" if user.is_staff else "you are not in a team yet"
        raise InvalidInput(who, field="team_id")
    return team


def current(db: Session, *, team_id: int) -> TeamModel | None:
    """The team's current model (its newest), or None."""
    query = select(TeamModel).where(TeamModel.team_id == team_id).order_by(TeamModel.id.desc())
    return db.scalars(query.limit(1)).first()


def history(db: Session, *, team_id: int, limit: int = 50) -> list[TeamModel]:
    """The team's saved models, newest first."""
    query = select(TeamModel).where(TeamModel.team_id == team_id).order_by(TeamModel.id.desc())
    return list(db.scalars(query.limit(limit)))


def save(
    db: Session,
    *,
    team_id: int,
    user: User,
    model: PlantModel,
    source: ModelSource,
    source_run_id: int | None = None,
    residual_rms_deg: float | None = None,
    sigma: dict[str, Any] | None = None,
    note: str = "",
) -> TeamModel:
    """Make ``model`` the team's current model (the previous ones stay as history)."""
    row = TeamModel(
        team_id=team_id,
        k=model.k,
        zeta=model.zeta,
        wn_rad_s=model.wn_rad_s,
        deadzone=model.deadzone,
        source=source,
        source_run_id=source_run_id,
        residual_rms_deg=residual_rms_deg,
        sigma=sigma,
        note=note,
        created_by_id=user.id,
    )
    db.add(row)
    db.flush()
    return row


def plant_of(row: TeamModel) -> PlantModel:
    """A saved row as a plant."""
    return PlantModel(row.k, row.zeta, row.wn_rad_s, row.deadzone)


def plant_for_team(db: Session, *, team_id: int | None) -> ResolvedPlant:
    """The team's current model, or the paper's motor when it has none (or no team)."""
    row = None if team_id is None else current(db, team_id=team_id)
    if row is None:
        return ResolvedPlant(PlantModel.paper(), "paper")
    return ResolvedPlant(plant_of(row), "team", row.id)


def resolve(
    db: Session, *, user: User, given: PlantIn | None, team_id: int | None
) -> ResolvedPlant:
    """``given``, else the caller's (or the named) team's model, else the paper's."""
    if given is not None:
        return ResolvedPlant(given.to_model(), "request")
    return plant_for_team(db, team_id=own_team(db, user=user, team_id=team_id))


def get_current(db: Session, *, user: User, team_id: int | None) -> TeamModel:
    """The current model of the caller's (or the named) team; ``NotFound`` when none."""
    team = required_team(db, user=user, team_id=team_id)
    row = current(db, team_id=team)
    if row is None:
        raise NotFound(f"team {team} has no saved model yet")
    return row
