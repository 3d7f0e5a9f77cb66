"""The queue policy and its forecast, as pure functions: who is served next, and when."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

from app.scheduling.forecast import Latency, forecast
from app.scheduling.policy import QueuedRun, Reservation, choose, fair_order

NOW = datetime(2027, 2, 1, 9, 0, tzinfo=UTC)
NO_LATENCY = Latency(start_s=0.0, end_s=0.0)


def runs(*specs: tuple[str, int | None]) -> list[QueuedRun]:
    """Queued runs 1, 2, … of 10 s: (team, requested station or None) each."""
    return [QueuedRun(i + 1, team, station, 10.0) for i, (team, station) in enumerate(specs)]


def picked(pairs: list[tuple[QueuedRun, int]]) -> list[tuple[int, int]]:
    """(run id, station id) of each pick."""
    return [(run.id, station) for run, station in pairs]


def session(station: int, team: str, hours: float = 2.0) -> Reservation:
    """``station`` reserved for ``team`` from NOW for ``hours``."""
    return Reservation(station, team, NOW, NOW + timedelta(hours=hours))


def test_a_team_with_one_run_is_not_starved_by_a_team_with_ten() -> None:
    """Ten runs of team a, then one of b: b is served second, not eleventh."""
    queue = runs(*[("a", None)] * 10, ("b", None))
    assert picked(choose(free=[1, 2], queued=queue, reservations=[], served={}, now=NOW)) == [
        (1, 1),
        (11, 2),
    ]


def test_the_least_recently_served_team_goes_first() -> None:
    """b was served longer ago than a, so b's later run goes before a's earlier one."""
    queue = runs(("a", None), ("b", None))
    served = {"a": 200.0, "b": 100.0}
    assert picked(choose(free=[1], queued=queue, reservations=[], served=served, now=NOW)) == [
        (2, 1)
    ]
    assert served["b"] > served["a"], "the team served goes to the back of the round"


def test_round_robin_order_of_a_backlog() -> None:
    """With every station open, the backlog interleaves the teams: a b c a b a."""
    queue = runs(("a", None), ("a", None), ("a", None), ("b", None), ("b", None), ("c", None))
    assert [r.id for r in fair_order(queue, {})] == [1, 4, 6, 2, 5, 3]


def test_a_run_for_a_busy_station_waits_and_lets_its_team_pass() -> None:
    """a's first run wants station 2 (busy); a's second run takes station 1 meanwhile."""
    queue = runs(("a", 2), ("a", None))
    assert picked(choose(free=[1], queued=queue, reservations=[], served={}, now=NOW)) == [(2, 1)]


def test_a_session_station_serves_its_team_first() -> None:
    """Station 1 is team s's during its session: s's run takes it although a queued first."""
    queue = runs(("a", None), ("s", None))
    pairs = choose(free=[1], queued=queue, reservations=[session(1, "s")], served={}, now=NOW)
    assert picked(pairs) == [(2, 1)]


def test_others_backfill_a_session_station_only_while_its_team_has_nothing_queued() -> None:
    """a's runs take open station 2 first, and station 1 only because team s has no run."""
    queue = runs(("a", None), ("a", None))
    pairs = choose(free=[1, 2], queued=queue, reservations=[session(1, "s")], served={}, now=NOW)
    assert picked(pairs) == [(1, 2), (2, 1)]


def test_a_session_is_over_at_its_end() -> None:
    """After the session, its station is open to every team in the usual order."""
    queue = runs(("a", None), ("s", None))
    later = NOW + timedelta(hours=3)
    pairs = choose(free=[1], queued=queue, reservations=[session(1, "s")], served={}, now=later)
    assert picked(pairs) == [(1, 1)]


def test_forecast_follows_the_stations_expected_ends() -> None:
    """Two stations, one busy for 4 s more: runs start at 0 s, 4 s, 10 s, 14 s."""
    stations = {1: NOW, 2: NOW + timedelta(seconds=4)}
    queue = runs(("a", None), ("b", None), ("c", None), ("d", None))
    found = forecast(
        stations=stations, queued=queue, reservations=[], served={}, now=NOW, latency=NO_LATENCY
    )
    assert [(found[i].position, found[i].eta) for i in (1, 2, 3, 4)] == [
        (1, NOW),
        (2, NOW + timedelta(seconds=4)),
        (3, NOW + timedelta(seconds=10)),
        (4, NOW + timedelta(seconds=14)),
    ]


def test_forecast_counts_the_stations_overhead() -> None:
    """Each run occupies its station for start + duration + end latency."""
    queue = runs(("a", None), ("a", None))
    found = forecast(
        stations={1: NOW},
        queued=queue,
        reservations=[],
        served={},
        now=NOW,
        latency=Latency(start_s=0.5, end_s=0.25),
    )
    assert found[2].eta == NOW + timedelta(seconds=0.5 + 10.75)


def test_a_run_no_station_can_take_has_no_eta_and_ranks_last() -> None:
    """A run for station 9 (not in service) has no start time; the others are unaffected."""
    queue = runs(("a", 9), ("b", None))
    found = forecast(
        stations={1: NOW}, queued=queue, reservations=[], served={}, now=NOW, latency=NO_LATENCY
    )
    assert (found[2].position, found[2].eta) == (1, NOW)
    assert (found[1].position, found[1].eta) == (2, None)


def test_forecast_with_no_station_ranks_in_round_robin_order() -> None:
    """No station in service: every run waits without an eta, ranked as it would be served."""
    queue = runs(("a", None), ("a", None), ("b", None))
    found = forecast(
        stations={}, queued=queue, reservations=[], served={}, now=NOW, latency=NO_LATENCY
    )
    assert {i: (e.position, e.eta) for i, e in found.items()} == {
        1: (1, None),
        3: (2, None),
        2: (3, None),
    }


def test_a_run_for_a_session_station_waits_for_the_team_then_backfills() -> None:
    """Team a asks for station 1, reserved for team s: s's queued run goes first, then a's."""
    queue = runs(("s", None), ("a", 1))
    reservation = session(1, "s", hours=1)
    found = forecast(
        stations={1: NOW},
        queued=queue,
        reservations=[reservation],
        served={},
        now=NOW,
        latency=NO_LATENCY,
    )
    assert found[1].eta == NOW
    assert found[2].eta == NOW + timedelta(seconds=10), "backfill once s has nothing queued"


def test_a_session_team_keeps_its_station_against_round_robin() -> None:
    """Without the session a's run would come second; during it, after both of s's runs."""
    queue = runs(("s", None), ("s", None), ("a", 1))
    common = {"stations": {1: NOW}, "queued": queue, "served": {}, "now": NOW}
    plain = forecast(reservations=[], latency=NO_LATENCY, **common)  # type: ignore[arg-type]
    held = forecast(
        reservations=[session(1, "s")],
        latency=NO_LATENCY,
        **common,  # type: ignore[arg-type]
    )
    assert [plain[i].position for i in (1, 2, 3)] == [1, 3, 2]
    assert [held[i].position for i in (1, 2, 3)] == [1, 2, 3]
    assert held[3].eta == NOW + timedelta(seconds=20)


def test_a_newcomer_joins_the_end_of_the_round() -> None:
    """Team a, waiting since t=50 and served at t=100, goes before team n who submitted at t=150;
    team h, served at t=200, goes after n."""
    queue = [
        QueuedRun(1, "h", None, 10.0, submitted=10.0),
        QueuedRun(2, "a", None, 10.0, submitted=50.0),
        QueuedRun(3, "n", None, 10.0, submitted=150.0),
    ]
    served = {"a": 100.0, "h": 200.0}
    pairs = choose(free=[1, 2, 3], queued=queue, reservations=[], served=served, now=NOW)
    assert picked(pairs) == [(2, 1), (3, 2), (1, 3)]


def test_with_every_station_offline_the_ranking_still_follows_the_sessions() -> None:
    """Before the lab opens (no station online), team s's run ranks first on its session's
    station; neither run has a start time."""
    queue = runs(("a", None), ("s", None))
    found = forecast(
        stations={},
        queued=queue,
        reservations=[session(1, "s")],
        served={},
        now=NOW,
        latency=NO_LATENCY,
        all_stations=[1],
    )
    assert {i: (e.position, e.eta) for i, e in found.items()} == {2: (1, None), 1: (2, None)}
