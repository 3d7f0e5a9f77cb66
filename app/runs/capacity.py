"""How many samples a run may log: as many as a station that could execute it can.

The limit comes from one place: what the connected agents declare in their ``hello``
capabilities (``max_samples``), else the setting ``max_run_samples`` (by default the NXT
runner's 20 000). A run for a given station is held to that station's limit; a run for any
station to the largest.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from app.core.errors import InvalidInput
from app.core.settings import Settings

Declared = Mapping[int, int]
"""Station id → the samples its connected agent declares it can log."""


def declared_max_samples(registry: object) -> dict[int, int]:
    """What the connected agents declare, from ``registry.capabilities()`` (station id → the
    ``hello`` capabilities dict) when the agent registry keeps them; empty until it does.

    The one place where the agent registry is read: wire its capabilities here."""
    capabilities = getattr(registry, "capabilities", None)
    if not callable(capabilities):
        return {}
    declared: dict[int, int] = {}
    for station_id, caps in dict(capabilities()).items():
        value = _max_samples(caps)
        if value is not None:
            declared[int(station_id)] = value
    return declared


def _max_samples(caps: Any) -> int | None:
    value = caps.get("max_samples") if isinstance(caps, Mapping) else None
    if isinstance(value, int) and not isinstance(value, bool) and value > 0:
        return value
    return None


def max_run_samples(*, settings: Settings, declared: Declared, station_id: int | None) -> int:
    """The most samples a run may log on ``station_id`` (None: on any station)."""
    if station_id is not None:
        return declared.get(station_id, settings.max_run_samples)
    return max(declared.values(), default=settings.max_run_samples)


def check_samples(
    *, ts_ms: int, duration_s: float, settings: Settings, declared: Declared, station_id: int | None
) -> None:
    """Refuse (``InvalidInput`` on ``duration_s``) a run no station could log completely."""
    limit = max_run_samples(settings=settings, declared=declared, station_id=station_id)
    n_samples = round(duration_s * 1000 / ts_ms)  # as RunSpec.n_samples counts them
    if n_samples > limit:
        where = "the station logs" if station_id is not None else "stations log"
        raise InvalidInput(
            f"{duration_s:g} s at Ts = {ts_ms} ms is {n_samples} samples; {where} at most "
            f"{limit}: shorten the run to {limit * ts_ms / 1000:g} s or lengthen ts_ms",
            field="duration_s",
        )
