"""Server-side cost of a calibration verdict, a health verdict and an unpaced twin run.

Run from the repository root::

    .venv/bin/python bench/health_speed.py [--repeat 15]

A calibration verdict is the Lab 1 fits of the standard 10 s pulse run (1000 samples at 10 ms),
the linear one and the one with friction that the Lab 1 page makes by default;
a health verdict the fit of the 2.5 s test with ζ fixed plus the baseline's prediction. Both run
in the worker thread that stores the station's result. An unpaced twin run is the 10 s pulse on
a ``SimDevice`` in its own event loop, as ``app.runs.twin_runner`` executes it with
``NXTLAB_TWIN_REALTIME=false`` (paced twins take their duration, as on a station). Each figure
is the median of ``--repeat`` runs (time.perf_counter). It reports; it does not test.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.stations import calibration, health
from hardware.control.spec import spec_from_dict
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant, params_for_model
from hardware.station.sim_device import SimDevice

CALIBRATION = spec_from_dict(dict(calibration.REQUESTS["calibration"]))
HEALTH = spec_from_dict(dict(calibration.REQUESTS["health"]))


def _median_ms(action: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        action()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1000


def main() -> None:
    """Print the three figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    repeat = parser.parse_args().repeat
    cal = simulate(CALIBRATION, NxtPlant()).columns
    baseline = health.fit_pulse_test(cal[3], cal[2], 10).model
    check = simulate(HEALTH, NxtPlant()).columns
    twin = NxtPlant(params_for_model(baseline.k, baseline.wn_rad_s))

    def twin_run() -> object:
        device = SimDevice(plant=twin, realtime=False)
        return asyncio.run(device.run(CALIBRATION, 1, lambda _batch: None, asyncio.Event()))

    figures = {
        "calibration verdict (2 fits of 1000 samples)": lambda: (
            health.fit_pulse_test(cal[3], cal[2], 10),
            health.fit_pulse_test(cal[3], cal[2], 10, friction=True),
        ),
        "health verdict (fit of 250 samples + prediction)": lambda: health.judge(
            baseline=baseline, u=check[3], y_deg=check[2], ts_ms=10, tolerance=0.25
        ),
        "unpaced twin run (10 s pulse, SimDevice)": twin_run,
    }
    for name, action in figures.items():
        print(f"{name:52s} {_median_ms(action, repeat):8.1f} ms")


if __name__ == "__main__":
    main()
