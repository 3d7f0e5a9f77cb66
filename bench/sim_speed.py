"""Speed of the closed-loop simulator against python-control's ``forced_response``.

Run from the repository root::

    .venv/bin/python bench/sim_speed.py [--repeat 15]

Two 10 s experiments: a P controller (kp = 0.5) on a 200° step, and the Lab 1 open-loop pulse
(20 units, 2.5 s on / 2.5 s off). Ours: ``hardware.sim.loop.simulate`` (the universal runtime,
sampled every Ts, against ``NxtPlant`` at 1 ms resolution), with the faithful plant (friction,
backlash, battery sag) and with the linear one, at Ts = 10 ms (the Lab setting) and Ts = 1 ms.
Reference: ``control.forced_response`` on the linear version of the same experiment, built as
the discrete closed loop of the zoh plant at 1 ms (P at 1 ms, or the open-loop zoh plant for the
pulse), 10 001 samples. Each figure is the median of ``--repeat`` runs (time.perf_counter);
the runs of one experiment (reference and simulators) take turns, so that a change in the
machine's load during the measurement affects them alike. It reports; it does not test: the
exit code is 0 whatever the ratio.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import control
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hardware.control.references import Pulse, Reference, Step
from hardware.control.spec import LtiController, RunSpec
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant, PlantParams

DURATION_S = 10.0
KP = 0.5
TARGET_RATIO = 5.0


def median_ms(runs: dict[str, Callable[[], object]], repeat: int) -> dict[str, float]:
    """Median wall time [ms] of each of ``runs`` over ``repeat`` rounds in which every run is
    called once, in turn (after one warm-up call each)."""
    times: dict[str, list[float]] = {name: [] for name in runs}
    for run in runs.values():
        run()
    for _ in range(repeat):
        for name, run in runs.items():
            start = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(values) * 1e3 for name, values in times.items()}


def p_controller(kp: float) -> LtiController:
    """The stateless controller u = kp·(r − y)."""
    d = np.array([[kp, -kp]])
    return LtiController(
        np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), d, np.zeros((0, 1)), np.zeros(0)
    )


def reference_run(closed_loop: bool, reference: Reference) -> Callable[[], object]:
    """forced_response of the linear loop, zoh plant and (if closed) P controller at 1 ms."""
    plant = control.c2d(control.tf([8.34 * 1600.0], [1.0, 80.0, 1600.0, 0.0]), 0.001, "zoh")
    system = control.feedback(KP * plant, 1) if closed_loop else plant
    t = np.arange(round(DURATION_S * 1000) + 1) / 1000
    r = np.array([reference.value(ti) for ti in t])
    return lambda: control.forced_response(system, t, r)


def main(argv: list[str] | None = None) -> int:
    """Print the timing table; returns the exit code (always 0)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15, help="runs per figure (median)")
    repeat = parser.parse_args(argv).repeat
    cases: list[tuple[str, bool, Reference]] = [
        ("P kp=0.5, 200° step", True, Step(200.0)),
        ("Lab 1 pulse 20/2.5 s", False, Pulse(20.0, 2.5, 5.0)),
    ]
    plants = {"faithful": PlantParams(), "linear": PlantParams.linear()}
    print(f"10 s of loop, plant at 1 ms; median of {repeat} runs; target ratio ≥ {TARGET_RATIO:g}×")
    print("reference: control.forced_response, discrete zoh loop at 1 ms (10 001 samples)\n")
    print(f"{'experiment':<22} {'simulator':<20} {'time':>9} {'forced_response':>16} {'ratio':>7}")
    for name, closed, reference in cases:
        controller = p_controller(KP) if closed else LtiController.open_loop()
        runs: dict[str, Callable[[], object]] = {"base": reference_run(closed, reference)}
        for ts_ms in (10, 1):
            spec = RunSpec(ts_ms, DURATION_S, reference, controller)
            for label, params in plants.items():
                plant = NxtPlant(params)
                runs[f"{label}, Ts {ts_ms} ms"] = functools.partial(simulate, spec, plant)
        medians = median_ms(runs, repeat)
        base = medians.pop("base")
        for sim, ours in medians.items():
            ratio = base / ours
            mark = "" if ratio >= TARGET_RATIO else "  (below target)"
            print(f"{name:<22} {sim:<20} {ours:7.2f}ms {base:14.2f}ms {ratio:6.1f}×{mark}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
