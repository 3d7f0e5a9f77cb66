"""A fleet of virtual bricks in one process: the demo's 15 stations as NXTs on local TCP ports.

Each brick has its own seeded plant (a station keeps its character) and its own
:class:`~hardware.sim.vbrick_server.VirtualBrickServer`; one clock thread advances them all, so
15 bricks cost one thread waking every :data:`TICK_S` instead of 15 waking every millisecond
(the bricks integrate and run the runner's samples at their exact 1 ms instants inside each
advance, so only the timing of replies coarsens, never a log).

``with_runner`` puts the runner's file on every brick, as on bricks a lab has prepared: the
virtual brick emulates the runner by its file name (hardware/sim/vbrick_runner.py), so the demo
needs no NXC compiler. Without it, the first connection of a station compiles and uploads the
runner, as with a new real brick.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import TracebackType
from typing import Final, Self

from hardware.nxt.runner.protocol import RUNNER_FILENAME
from hardware.sim.plant import NxtPlant
from hardware.sim.vbrick import VirtualBrick
from hardware.sim.vbrick_fs import OK
from hardware.sim.vbrick_link import RealTimeClock
from hardware.sim.vbrick_server import LinkProfile, VirtualBrickServer

TICK_S: Final = 0.005
"""How often the fleet's clock advances every brick [s]."""
PREINSTALLED_IMAGE: Final = b"nxtlab runner (emulated by the virtual brick)\n"


def install_runner(brick: VirtualBrick, image: bytes = PREINSTALLED_IMAGE) -> None:
    """Store the runner's file on ``brick`` as an upload would; RuntimeError if flash refuses."""
    fs = brick.fs
    status, handle = fs.open_write(RUNNER_FILENAME, len(image))
    if status == OK:
        status, _ = fs.write(handle, image)
        fs.close(handle)
    if status != OK:
        raise RuntimeError(f"cannot store {RUNNER_FILENAME} on the virtual brick: 0x{status:02X}")


@dataclass
class Fleet:
    """Started servers for ``count`` bricks; :attr:`urls` in order. A context manager."""

    servers: list[VirtualBrickServer]
    clock: RealTimeClock
    closed: bool = field(default=False)

    @property
    def urls(self) -> list[str]:
        """The ``tcp://host:port`` of each brick, in order."""
        return [server.url for server in self.servers]

    def close(self) -> None:
        """Stop the clock and every server (idempotent)."""
        if not self.closed:
            self.closed = True
            self.clock.stop()
            for server in self.servers:
                server.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def serve_fleet(
    count: int,
    *,
    host: str = "127.0.0.1",
    base_port: int = 0,
    seed_base: int = 1,
    with_runner: bool = True,
    link: LinkProfile | None = None,
    names: list[str] | None = None,
    seeds: list[int] | None = None,
) -> Fleet:
    """Start ``count`` bricks on ``base_port``, ``base_port + 1``, … (0: any free ports).

    Brick i has the plant of seed ``seeds[i]`` (default ``seed_base + i``) and the name
    ``names[i]`` (default ``NXT-01``, …); ``link`` applies the same latency/fault profile to
    every link.
    Raises ``ValueError`` for ``count < 1`` and OSError when a port is taken (nothing is left
    running then).
    """
    if count < 1:
        raise ValueError("count must be at least 1")
    labels = names or [f"NXT-{i + 1:02d}" for i in range(count)]
    plant_seeds = seeds or [seed_base + i for i in range(count)]
    bricks = []
    for i in range(count):
        brick = VirtualBrick(NxtPlant.from_seed(plant_seeds[i]), name=labels[i][:15])
        if with_runner:
            install_runner(brick)
        bricks.append(brick)
    servers: list[VirtualBrickServer] = []
    try:
        for i, brick in enumerate(bricks):
            port = base_port + i if base_port else 0
            servers.append(VirtualBrickServer(brick, host, port, link=link).start())
    except OSError:
        for server in servers:
            server.close()
        raise
    clock = RealTimeClock(bricks, tick_s=TICK_S)
    clock.start()
    return Fleet(servers, clock)
