"""Speed of the labs' computations: the Lab 1 fit, and predictions against forced_response.

Run from the repository root::

    .venv/bin/python bench/labs_speed.py [--repeat 15]

Fit: ``app.labs.fit.fit_model`` on 10 s of a two-height pulse train (20 and 40 units, 2.5 s
on / 2.5 s off) through a motor with k = 8.34, ζ = 1, ωn = 40, a dead zone of 3 units,
0.3° of noise and 1° truncation, at 100 Hz and at 1 kHz (targets ≤ 20 ms and ≤ 200 ms); and
the friction model (``friction=True``, what a stored motor run gets: ζ ≥ 1 fitted with Coulomb
friction, breakaway and the gears' ripple) on the paper's pulse run (20 units, 2.5 s on / 2.5 s
off) of demo station S01's simulated motor, same targets. Beside each fit, as a reference
measured in the same run (the machine may be loaded), ``control.forced_response`` of the
paper's eq. 1 (zoh) on the same input: "×ref" is the fit's time in units of it. The fits'
targets are judged on their CPU time (``time.process_time``), which others' load on a shared
machine inflates far less than the wall time.

Prediction: ``app.labs.predict.predict`` (the universal runtime via ``hardware.sim.loop``)
for 10 s of closed loop, on the model plant and on the faithful plant, against
``control.forced_response`` on the same linear loop (zoh plant and the compiled controller,
without rounding or saturation) at the same sample period, in the same run: Lab 2's PI
(kp = 0.5, ki = 5) on a 100°/s ramp and Lab 3's state feedback with the γ = 10 prediction
estimator on the 20° pulse, at Ts = 10 ms and 1 ms. Target ratio ≥ 5×. Each figure is the
median of ``--repeat`` runs (time.perf_counter). It reports; it does not test: the exit code is
0 whatever the figures.
"""

from __future__ import annotations

import argparse
import functools
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

# As `nxtlab serve` does (app/cli.py): one BLAS thread, set before numpy loads. OpenBLAS's own
# threads make these small problems several times slower on a busy machine.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import control
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.labs.compile import compile_design, compile_pid
from app.labs.estimator import design_estimator
from app.labs.fit import fit_model
from app.labs.linear_plant import LinearPlant
from app.labs.pid import PidGains
from app.labs.plant import PlantModel
from app.labs.predict import predict
from app.labs.statespace import PoleSpec, design_discrete
from hardware.control.references import Pulse, Ramp, Reference
from hardware.control.spec import LtiController, RunSpec
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant

DURATION_S = 10.0
FIT_TARGET_MS = {10: 20.0, 1: 200.0}
TARGET_RATIO = 5.0
PAPER = PlantModel.paper()


def median_ms(
    run: Callable[[], object], repeat: int, clock: Callable[[], float] = time.perf_counter
) -> float:
    """Median time [ms] by ``clock`` (wall by default) of ``repeat`` calls of ``run`` (after
    one warm-up call)."""
    run()
    times = []
    for _ in range(repeat):
        start = clock()
        run()
        times.append(clock() - start)
    return statistics.median(times) * 1e3


def lab1_run(ts_ms: int) -> tuple[np.ndarray, np.ndarray]:
    """(u, y_deg) of the fit's synthetic experiment at ``ts_ms``."""
    n = round(DURATION_S * 1000 / ts_ms)
    t_ms = np.arange(n) * ts_ms
    u = np.where(t_ms % 5000 < 2500, np.where(t_ms // 5000 % 2 == 0, 20.0, 40.0), 0.0)
    plant = LinearPlant(PlantModel(8.34, 1.0, 40.0, deadzone=3.0))
    angles = []
    for value in u:
        angles.append(plant.true_angle_deg)
        plant.advance(int(value), ts_ms)
    noise = np.random.default_rng(0).normal(0.0, 0.3, n)
    return u, np.floor(np.array(angles) + noise)


def station_run(ts_ms: int) -> tuple[np.ndarray, np.ndarray]:
    """(u, y_deg) of the paper's pulse run on station S01's simulated motor at ``ts_ms``."""
    spec = RunSpec(ts_ms, DURATION_S, Pulse(20.0, 2.5, 5.0))
    _, _, y, u = simulate(spec, NxtPlant.from_seed(1)).columns
    return u, y


def reference_ms(u: np.ndarray, ts_ms: int, repeat: int) -> float:
    """Median time [ms] of control.forced_response of eq. 1 (zoh) on ``u``: the yardstick."""
    system = PAPER.zoh(ts_ms).state_space()
    t = np.arange(len(u)) * ts_ms / 1000.0
    return median_ms(lambda: control.forced_response(system, t, u), repeat)


def linear_loop(controller: LtiController, ts_ms: int) -> control.StateSpace:
    """r → y of the zoh plant and ``controller`` with neither rounding nor saturation."""
    plant = PAPER.zoh(ts_ms).state_space()
    ap, bp, cp = plant.A, plant.B, plant.C
    a, b, c, d, e = controller.A, controller.B, controller.C, controller.D, controller.E
    d_r, d_y = d[0, 0], d[0, 1]
    # u = c·x + d_r·r + d_y·y;  x⁺ = a·x + b·[r, y] + e·u;  y = cp·xp
    top = np.hstack([ap + bp * d_y @ cp, bp @ c])
    bottom = np.hstack([b[:, 1:] @ cp + e * d_y @ cp, a + e @ c])
    b_r = np.vstack([bp * d_r, b[:, :1] + e * d_r])
    c_cl = np.hstack([cp, np.zeros((1, a.shape[0]))])
    return control.ss(np.vstack([top, bottom]), b_r, c_cl, 0, ts_ms / 1000.0)


def forced(controller: LtiController, ts_ms: int, reference: Reference) -> Callable[[], object]:
    """forced_response of the linear loop over the run's samples."""
    system = linear_loop(controller, ts_ms)
    n = round(DURATION_S * 1000 / ts_ms)
    t = np.arange(n) * ts_ms / 1000.0
    r = np.array([reference.value(ti) for ti in t])
    return lambda: control.forced_response(system, t, r)


def controllers(ts_ms: int) -> list[tuple[str, LtiController, Reference]]:
    """The two experiments at ``ts_ms``."""
    design = design_discrete(PAPER, PoleSpec(0.5, 40.0, 60.0), ts_ms)
    estimator = design_estimator(design, gamma=10.0)
    return [
        ("PI 0.5/5, ramp", compile_pid(PidGains(0.5, ki=5.0), ts_ms), Ramp(100.0)),
        ("SF + est. γ=10, pulse", compile_design(design, estimator), Pulse(20.0, 2.5, 5.0)),
    ]


def fit_times(run: Callable[[], object], repeat: int) -> tuple[float, float]:
    """(wall, CPU) median times [ms] of a fit."""
    return median_ms(run, repeat), median_ms(run, repeat, time.process_time)


def fit_row(
    ts_ms: int, times: tuple[float, float], target: float, ref_ms: float, found: str
) -> str:
    """One fit's line: rate, wall and CPU time, target (judged on the CPU time, which a loaded
    machine inflates less), the reference's wall time and the ratio of wall times, values."""
    wall, cpu = times
    mark = "" if cpu <= target else "  (above target)"
    rate = 1000 // ts_ms
    ratio = f"ref {ref_ms:6.2f} ms = {wall / ref_ms:4.1f}×ref"
    return (
        f"  {rate:>5} Hz  {wall:7.2f} ms (CPU {cpu:6.2f})  target ≤ {target:g} ms{mark}  "
        f"{ratio}   ({found})"
    )


def main(argv: list[str] | None = None) -> int:
    """Print the figures; returns the exit code (always 0)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15, help="runs per figure (median)")
    repeat = parser.parse_args(argv).repeat
    print(f"median of {repeat} runs\n\nLab 1 fit, 10 s of data (k, ζ, ωn, dead zone)")
    for ts_ms, target in FIT_TARGET_MS.items():
        u, y = lab1_run(ts_ms)
        run = functools.partial(fit_model, u=u, y_deg=y, ts_ms=ts_ms)
        m = run().model
        found = f"k {m.k:.4f} ζ {m.zeta:.3f} ωn {m.wn_rad_s:.2f} d {m.deadzone:.3f}"
        print(fit_row(ts_ms, fit_times(run, repeat), target, reference_ms(u, ts_ms, repeat), found))
    print("\nLab 1 fit with friction, S01's motor (k, ζ, ωn, Coulomb, breakaway, ripple)")
    for ts_ms, target in FIT_TARGET_MS.items():
        u, y = station_run(ts_ms)
        run = functools.partial(fit_model, u=u, y_deg=y, ts_ms=ts_ms, friction=True)
        m = run().model
        found = f"k {m.k:.4f} ζ {m.zeta:.3f} ωn {m.wn_rad_s:.2f} c {m.deadzone:.3f}"
        print(fit_row(ts_ms, fit_times(run, repeat), target, reference_ms(u, ts_ms, repeat), found))
    print(f"\nPrediction, 10 s of closed loop; target ratio ≥ {TARGET_RATIO:g}×")
    print("reference: control.forced_response on the same linear loop at the same Ts\n")
    header = f"{'experiment':<22} {'Ts':>5} {'plant':<9} {'predict':>9} {'forced_resp.':>13}"
    print(f"{header} {'ratio':>7}")
    for ts_ms in (10, 1):
        for name, controller, reference in controllers(ts_ms):
            base = median_ms(forced(controller, ts_ms, reference), repeat)
            spec = RunSpec(ts_ms, DURATION_S, reference, controller)
            for label, faithful in (("model", False), ("faithful", True)):
                prediction = functools.partial(predict, spec, PAPER, faithful=faithful)
                ours = median_ms(prediction, repeat)
                ratio = base / ours
                mark = "" if ratio >= TARGET_RATIO else "  (below target)"
                row = f"{name:<22} {ts_ms:>3}ms {label:<9} {ours:7.2f}ms {base:11.2f}ms"
                print(f"{row} {ratio:6.1f}×{mark}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
