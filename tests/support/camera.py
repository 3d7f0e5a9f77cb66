"""A station agent with a virtual camera, run in its own thread (see ``tests.support.live``),
and a client of the video websockets."""

from __future__ import annotations

import asyncio
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from websockets.asyncio.client import ClientConnection

from hardware.station.agent import StationAgent, StationConfig
from hardware.station.camera import CameraSettings, VirtualCamera, pointer_angle
from hardware.station.camera_frames import VideoFrame, decode_video_frame
from tests.support.live import Agents
from tests.support.patience import patient

SMALL = CameraSettings("virtual", width=320, height=240, fps=10.0)


class CameraAgent(Agents):
    """One station agent with a virtual camera; ``camera`` is it (``unplug()`` for tests)."""

    def __init__(self, ws_url: str, token: str, settings: CameraSettings = SMALL) -> None:
        self.agent = StationAgent(ws_url, StationConfig(token=token, name="cam", camera=settings))
        assert isinstance(self.agent.camera, VirtualCamera)
        self.camera: VirtualCamera = self.agent.camera
        super().__init__(ws_url, [])

    def _start(self, ws_url: str, stations: list[StationConfig]) -> None:
        async def main() -> None:
            await self.agent.serve(self._stop)

        self._task = asyncio.run_coroutine_threadsafe(main(), self._loop)


@dataclass
class VideoClient:
    """Reads a video websocket: its text messages and decoded frames."""

    ws: ClientConnection
    texts: list[dict[str, Any]] = field(default_factory=list)
    frames: list[VideoFrame] = field(default_factory=list)

    async def next(self, timeout_s: float = 10.0) -> dict[str, Any] | VideoFrame:
        raw = await asyncio.wait_for(self.ws.recv(), patient(timeout_s))
        if isinstance(raw, str):
            message: dict[str, Any] = json.loads(raw)
            self.texts.append(message)
            return message
        frame = decode_video_frame(raw)
        self.frames.append(frame)
        return frame

    async def frames_until(self, count: int, timeout_s: float = 20.0) -> list[VideoFrame]:
        async with asyncio.timeout(patient(timeout_s)):
            while len(self.frames) < count:
                await self.next(timeout_s)
        return self.frames


def angle_error(
    frame: VideoFrame, camera: VirtualCamera, t: np.ndarray, y: np.ndarray, scale: float = 1.0
) -> float:
    """How far [deg] the pointer in ``frame`` (a picture ``scale`` times the camera's size) is
    from the logged angle ``y`` within one frame period of the frame's run time."""
    cx, cy, r = camera.geometry
    shown = pointer_angle(frame.picture, (cx * scale, cy * scale, r * scale))
    assert shown is not None, "no pointer in the picture"
    period = 1.0 / camera.settings.fps
    near = y[(t >= frame.run_t_s - period) & (t <= frame.run_t_s + period)]
    assert near.size, f"no sample near t = {frame.run_t_s}"
    best = math.inf
    for value in near:
        diff = abs((shown - value + 180.0) % 360.0 - 180.0)
        best = min(best, diff)
    return best
