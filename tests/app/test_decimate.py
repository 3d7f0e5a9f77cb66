"""Thinning a run's live frames for the lab wall."""

from __future__ import annotations

import numpy as np

from app.realtime.decimate import Decimator
from hardware.station.frames import encode_frame


def _frames(ts_ms: int, sizes: list[int], *, skip: frozenset[int] = frozenset()) -> list[bytes]:
    """Live frames of a run sampled every ``ts_ms``, of the given sizes (``skip``: lost ones)."""
    out, first = [], 0
    for seq, n in enumerate(sizes):
        i = np.arange(first, first + n)
        t = i * ts_ms / 1000
        columns = [t, 10 + 0 * t, 3.0 * i, 10 + 0 * t]
        if seq not in skip:
            out.append(encode_frame(run_id=1, seq=seq, first_index=first, columns=columns))
        first += n
    return out


def test_one_sample_per_50_ms_of_run_time_whatever_the_batches() -> None:
    """At 10 ms, batches of 7, 1 and 23 samples: every 5th sample is kept, with its values."""
    decimator = Decimator()
    frames = _frames(10, [7, 1, 23] * 10)
    kept = decimator.feed(frames[:5]) + decimator.feed(frames[5:])
    t = np.array([p.t_s for p in kept])
    np.testing.assert_allclose(t, np.arange(0, 3.10, 0.05)[: t.size], atol=1e-6)
    assert t.size == 62  # samples 0, 5, … 305 of 310
    assert [p.y_deg for p in kept[:3]] == [0.0, 15.0, 30.0]
    assert {p.r for p in kept} == {10.0}
    assert decimator.position == len(frames)
    assert len(decimator.history) == 62


def test_slow_sampling_keeps_every_sample_and_a_gap_is_skipped() -> None:
    """At 70 ms every sample is past the next instant; a lost frame leaves a gap, not a shift."""
    decimator = Decimator()
    kept = decimator.feed(_frames(70, [3, 3, 3], skip=frozenset({1})))
    np.testing.assert_allclose([p.t_s for p in kept], [0, 0.07, 0.14, 0.42, 0.49, 0.56], atol=1e-6)


def test_logs_and_broken_frames_are_ignored() -> None:
    """The final LOG frame (float64) and a truncated frame add nothing."""
    decimator = Decimator()
    log = encode_frame(run_id=1, seq=0, first_index=0, columns=np.zeros((4, 10)), is_log=True)
    assert decimator.feed([log, _frames(10, [10])[0][:-4]]) == []
    assert decimator.position == 2


def test_a_sample_that_is_not_a_number_is_left_out() -> None:
    """A NaN angle at a decimation instant is skipped; the next instant is kept as usual."""
    t = np.arange(10) * 0.01
    y = np.where(np.arange(10) == 5, np.nan, 1.0)
    frame = encode_frame(run_id=1, seq=0, first_index=0, columns=[t, t, y, t])
    kept = Decimator().feed([frame])
    assert [p.t_s for p in kept] == [0.0]
