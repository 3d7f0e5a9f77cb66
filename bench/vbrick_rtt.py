"""Virtual-brick command round trips per second over loopback TCP (issue target ≥ 2 000/s).

Run: ``.venv/bin/python bench/vbrick_rtt.py [--commands 5000]``. The real driver
(``hardware.nxt.brick.Brick`` over ``open_transport("tcp://…")``) sends reply-required commands
one at a time to a real-time ``VirtualBrickServer`` with an instant link, and prints the rate and
the round-trip percentiles the driver itself recorded. It reports; it never fails on a target.
"""

from __future__ import annotations

import argparse
import time

from hardware.nxt.brick import Brick
from hardware.sim.plant import NxtPlant
from hardware.sim.vbrick import VirtualBrick
from hardware.sim.vbrick_server import VirtualBrickServer
from hardware.transports.base import open_transport

TARGET_PER_S = 2000


def _measure(brick: Brick, n: int, label: str, command: str) -> None:
    call = {"battery": brick.get_battery_level_mv, "output": lambda: brick.get_output_state(0)}
    start = time.perf_counter()
    for _ in range(n):
        call[command]()
    elapsed = time.perf_counter() - start
    rate = n / elapsed
    verdict = "PASS" if rate >= TARGET_PER_S else "MISS"
    print(f"  {label:<32} {rate:8.0f} round trips/s   {verdict} (target ≥ {TARGET_PER_S}/s)")


def main() -> None:
    """Measure and print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--commands", type=int, default=5000)
    args = parser.parse_args()
    with (
        VirtualBrickServer(VirtualBrick(NxtPlant.from_seed(1)), realtime=True) as server,
        open_transport(server.url) as transport,
    ):
        brick = Brick(transport)
        print(f"virtual brick at {server.url}, {args.commands} commands each, loopback TCP")
        _measure(brick, args.commands, "GETBATTERYLEVEL", "battery")
        _measure(brick, args.commands, "GETOUTPUTSTATE (25-byte reply)", "output")
        stats = brick.latency.summary()
        print(
            f"  driver's round trips: count {stats.count}, p50 {stats.p50_s * 1e3:.3f} ms, "
            f"p99 {stats.p99_s * 1e3:.3f} ms, max {stats.max_s * 1e3:.3f} ms"
        )


if __name__ == "__main__":
    main()
