"""What users see of a lab, as websocket clients that record it: a run's viewer, the lab wall.

Each watcher reads its socket in a task of the test's event loop and keeps every message with
the moment it arrived, so a test awaits conditions on what was received (:func:`until`) and
asserts on the whole record afterwards.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Self

import numpy as np
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed

from hardware.station.frames import Frame, decode_frame
from tests.support.cluster import GRACE_S, POLL_S
from tests.support.patience import patient

Message = dict[str, Any]
MAX_MESSAGE_BYTES = 32 * 2**20


@dataclass(frozen=True)
class Received:
    """One message: JSON text (``text``) or a binary frame (``frame``), and when it came."""

    at: float
    text: Message | None = None
    frame: Frame | None = None


class Watcher:
    """A websocket client that records everything it receives until it is closed."""

    def __init__(self, url: str, headers: dict[str, str]) -> None:
        self.url, self.headers = url, headers
        self.received: list[Received] = []
        self.close_code: int | None = None
        self.closed = False
        self.closed_by_server = False
        """The server closed the socket (not this client, when the test was done with it)."""
        self._leaving = False
        self._ws: ClientConnection | None = None
        self._task: asyncio.Task[None] | None = None

    async def __aenter__(self) -> Self:
        self._ws = await connect(
            self.url, additional_headers=self.headers, compression=None, max_size=MAX_MESSAGE_BYTES
        )
        self._task = asyncio.create_task(self._read(self._ws))
        return self

    async def __aexit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self._leaving = True
        if self._ws is not None:
            await self._ws.close()
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task

    async def _read(self, ws: ClientConnection) -> None:
        try:
            async for message in ws:
                now = time.monotonic()
                if isinstance(message, bytes):
                    self.received.append(Received(now, frame=decode_frame(message)))
                else:
                    self.received.append(Received(now, text=json.loads(message)))
        except ConnectionClosed:
            pass
        finally:
            self.closed, self.closed_by_server = True, not self._leaving
            self.close_code = ws.close_code

    @property
    def texts(self) -> list[Message]:
        """The JSON messages so far, in order."""
        return [r.text for r in self.received if r.text is not None]

    def texts_of(self, kind: str) -> list[Message]:
        """The JSON messages of ``type`` ``kind`` so far."""
        return [t for t in self.texts if t.get("type") == kind]


class RunWatcher(Watcher):
    """A viewer of ``/ws/runs/{run_id}`` on one process."""

    def __init__(self, ws_url: str, run_id: int, headers: dict[str, str]) -> None:
        super().__init__(f"{ws_url}/ws/runs/{run_id}", headers)
        self.run_id = run_id

    @property
    def frames(self) -> list[Frame]:
        """The live (not LOG) frames so far."""
        return [r.frame for r in self.received if r.frame is not None and not r.frame.is_log]

    def frames_after(self, moment: float) -> list[Frame]:
        """The live frames that arrived after ``moment`` (``time.monotonic()``)."""
        return [
            r.frame
            for r in self.received
            if r.frame is not None and not r.frame.is_log and r.at > moment
        ]

    @property
    def n_samples(self) -> int:
        """Samples received in live frames so far."""
        return sum(f.n_samples for f in self.frames)

    @property
    def end(self) -> Message | None:
        """The ``end`` message, once it came."""
        ends = self.texts_of("end")
        return ends[0] if ends else None

    def indices(self) -> list[int]:
        """The sample index of every live sample received, in order of arrival."""
        return [i for f in self.frames for i in range(f.first_index, f.first_index + f.n_samples)]

    def columns(self) -> np.ndarray:
        """The live samples received (rows t_s, r, y_deg, u), in order of arrival."""
        if not self.frames:
            return np.zeros((4, 0))
        return np.concatenate([f.columns[:4] for f in self.frames], axis=1)


class WallWatcher(Watcher):
    """A ``/ws/lab`` client (an instructor's lab wall) on one process."""

    def __init__(self, ws_url: str, headers: dict[str, str]) -> None:
        super().__init__(f"{ws_url}/ws/lab", headers)

    def points(self, run_id: int) -> np.ndarray:
        """Rows (t, y, r) of a run from the samples messages so far, in order."""
        rows = [
            row
            for message in self.texts_of("samples")
            for run in message["runs"]
            if run["run_id"] == run_id
            for row in zip(run["t"], run["y"], run["r"], strict=True)
        ]
        return np.array(rows, dtype=float).reshape(-1, 3)

    def saw_running(self, station_name: str) -> bool:
        """Whether some stations snapshot showed the station with a running run."""
        return any(
            (s.get("run") or {}).get("status") == "running"
            for message in self.texts_of("stations")
            for s in message["stations"]
            if s["name"] == station_name
        )


def _stored(data: dict[str, Any]) -> np.ndarray:
    """The stored samples (rows t_s, r, y_deg, u) as live frames carry them (float32)."""
    columns = [data["data"][name] for name in ("t_s", "r", "y_deg", "u")]
    return np.asarray(columns, dtype=np.float32).astype(np.float64)


def describe(viewer: RunWatcher, where: str) -> str:
    """One line on what ``viewer`` (on process ``where``) received, for assertion messages."""
    types = [t.get("type") for t in viewer.texts]
    return (
        f"viewer on {where}: {len(viewer.frames)} frames, {viewer.n_samples} samples, "
        f"messages {types}, end {viewer.end}, closed by the server {viewer.closed_by_server}"
    )


def _misses(indices: list[int], n: int) -> str:
    """What is wrong with the sample indices a viewer got, for a run of ``n`` samples."""
    repeated = len(indices) - len(set(indices))
    missing = sorted(set(range(n)) - set(indices))
    shown = f"{missing[:3]}…{missing[-3:]}" if len(missing) > 6 else str(missing)
    return f"{len(missing)} of {n} samples missing ({shown}), {repeated} received twice"


def expect_whole_run(viewer: RunWatcher, data: dict[str, Any], where: str) -> None:
    """The viewer got the run's every sample exactly once, in order and as stored, then the
    end message of a completed run."""
    n = data["n_samples"]
    seen = describe(viewer, where)
    assert viewer.texts and viewer.texts[0]["type"] == "run", seen
    indices = viewer.indices()
    whole = indices == list(range(n))
    assert whole, f"{_misses(indices, n)}: {seen}"
    np.testing.assert_array_equal(viewer.columns(), _stored(data), err_msg=seen)
    end = {"type": "end", "status": "completed", "reason": None, "n_samples": n}
    assert viewer.end == end, seen


async def until(
    condition: Callable[[], bool],
    *,
    timeout_s: float,
    settled: Callable[[], bool] | None = None,
) -> bool:
    """Wait until ``condition`` holds; whether it did. Gives up at ``patient(timeout_s)``, or
    :data:`~tests.support.cluster.GRACE_S` after ``settled`` (the outcome the awaited thing
    follows) was first seen true."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + patient(timeout_s)
    settled_at: float | None = None
    while not condition():
        now = loop.time()
        if settled_at is None and settled is not None and settled():
            settled_at = now
        if now > deadline or (settled_at is not None and now > settled_at + GRACE_S):
            return condition()
        await asyncio.sleep(POLL_S)
    return True
