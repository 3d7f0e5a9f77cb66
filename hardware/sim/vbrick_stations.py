"""Stations on virtual bricks hosted beside their agents: ``nxtlab agent --device vbrick``.

Each station gets a virtual NXT brick (:mod:`hardware.sim.vbrick_fleet`, one clock thread for
all) on a local TCP port, with the plant of the station's seed (1, 2, … in order when it has
none), and its agent drives that brick through :class:`~hardware.nxt.device.NxtDevice` over LCP
exactly as it drives a Bluetooth brick: the demo's stations take the real NXT path.

Because the brick lives in the agent's process, a virtual camera (``--camera virtual``) can film
its motor honestly: the pointer stands at the plant's true angle (before the encoder's
quantization) at the moment the picture is drawn, read from the plant itself, not from anything
the agent learnt over LCP. The protocol the agent speaks to the brick is unchanged.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Literal

from hardware.nxt.device import NxtDevice
from hardware.sim.plant import NxtPlant
from hardware.sim.vbrick_fleet import Fleet, serve_fleet
from hardware.station.agent import StationConfig


def _true_angle(plant: NxtPlant) -> Callable[[], float]:
    """What a camera beside ``plant`` sees: its true angle [deg] now."""
    return lambda: float(plant.true_angle_deg)


def vbrick_stations(
    stations: list[StationConfig],
    *,
    loop: Literal["brick", "pc"] = "brick",
    host: str = "127.0.0.1",
) -> tuple[Fleet, list[StationConfig]]:
    """Start one virtual brick per station and return the fleet (the caller closes it) and the
    stations, each now driving its brick (``kind="nxt"``) with the brick's true angle for its
    camera. ``loop`` is ``NxtDevice``'s: the loop on the brick (the runner) or on the PC."""
    seeds = [s.seed if s.seed is not None else i for i, s in enumerate(stations, start=1)]
    fleet = serve_fleet(
        len(stations), host=host, names=[f"NXT-{s.name}" for s in stations], seeds=seeds
    )
    driven = []
    for station, server in zip(stations, fleet.servers, strict=True):
        url, name = server.url, station.name

        def device(url: str = url, name: str = name) -> NxtDevice:
            return NxtDevice(url, name=name, loop=loop)

        driven.append(
            dataclasses.replace(
                station,
                kind="nxt",
                device_factory=device,
                true_angle=_true_angle(server.brick.plant),
            )
        )
    return fleet, driven
