"""What the three-process tests share: their runs, the identify reply, the station helpers."""

from __future__ import annotations

from hardware.station.agent import StationConfig
from tests.support.cluster import Cluster, LabApi, wait_until
from tests.support.factories import PULSE_RUN

FINAL = {"completed", "failed", "cancelled", "interrupted"}
RUN_1S = {**PULSE_RUN, "duration_s": 1.0}  # 100 samples at 10 ms
RUN_2S = {**PULSE_RUN, "duration_s": 2.0}
RUN_3S = {**PULSE_RUN, "duration_s": 3.0}
LONG_RUN = {**PULSE_RUN, "duration_s": 6.0}  # long enough to be stopped mid-way
IDENTIFIED = {
    "ok": True,
    "detail": "simulated station: nothing to hear (identify request recorded)",
}


def station(cluster: Cluster, name: str) -> StationConfig:
    return StationConfig(token=cluster.lab.station_tokens[name], name=name)


def online(api: LabApi, station_id: int, on: str = "a") -> None:
    """Wait until the station's agent is connected (status idle), as the API says on ``on``."""
    connected = wait_until(lambda: api.station(on, station_id)["status"] == "idle", timeout_s=20)
    assert connected, f"station {station_id} never came online: {api.station(on, station_id)}"
