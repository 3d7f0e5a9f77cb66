"""Live fan-out: bounded queues, drop-oldest, late joiners, and a stalled viewer delays nobody."""

from __future__ import annotations

import asyncio
from itertools import pairwise

import numpy as np

from app.realtime.hub import MERGED_BYTES, Hub, Payload
from hardware.station.frames import decode_frame, encode_frame


def test_a_stalled_viewer_delays_nobody_else() -> None:
    """A viewer that never finishes a send loses its own oldest frames; the others get all."""

    async def scenario() -> tuple[list[Payload], int]:
        hub = Hub(max_frames=8)
        received: list[Payload] = []
        never = asyncio.Event()

        async def healthy(payload: Payload) -> None:
            received.append(payload)

        async def stalled(_payload: Payload) -> None:
            await never.wait()

        viewer = hub.subscribe(1, healthy, prologue=[])
        blocked = hub.subscribe(1, stalled, prologue=[])
        for i in range(1000):  # one frame per event-loop turn, as frames arrive from an agent
            hub.publish(1, i.to_bytes(4, "little"))
            await asyncio.sleep(0)
        hub.end(1, "end")
        await asyncio.wait_for(viewer.wait(), 2)
        dropped = blocked.dropped
        blocked.cancel()
        return received, dropped

    received, dropped = asyncio.run(scenario())
    assert received[:-1] == [i.to_bytes(4, "little") for i in range(1000)]
    assert received[-1] == "end"
    assert dropped >= 1000 - 8 - 1


def test_a_late_joiner_first_gets_what_the_run_produced_so_far() -> None:
    """Frames published before a viewer subscribes arrive first, in order, then live ones."""

    async def scenario() -> list[Payload]:
        hub = Hub(max_frames=4)
        received: list[Payload] = []

        async def collect(payload: Payload) -> None:
            received.append(payload)

        for i in range(10):
            hub.publish(7, bytes([i]))
        viewer = hub.subscribe(7, collect, prologue=["hello"])
        hub.publish(7, bytes([10]))
        hub.end(7, "end")
        await asyncio.wait_for(viewer.wait(), 2)
        return received

    received = asyncio.run(scenario())
    assert received == ["hello", *(bytes([i]) for i in range(11)), "end"]


class _Socket:
    """Speaks the PreparedWriter interface; ``paused`` models a transport above its high-water
    mark. Both paths append to the same wire log, so order across them is checked."""

    def __init__(self) -> None:
        self.paused = False
        self.wire: list[tuple[str, Payload]] = []

    def ready(self) -> bool:
        return not self.paused

    def write(self, wire: bytes) -> bool:
        if self.paused:
            return False
        self.wire.append(("prepared", wire))
        return True

    async def send(self, payload: Payload) -> None:
        while self.paused:  # noqa: ASYNC110 - a transport's pause has no event to wait on here
            await asyncio.sleep(0.001)
        self.wire.append(("asgi", payload))


def test_prepared_writes_fall_back_to_the_queue_while_the_socket_is_backed_up() -> None:
    """Frames go out pre-framed while the socket takes them, queue in order while it is paused,
    and every frame arrives exactly once in sequence."""
    from app.realtime.wsproto import prepare

    async def scenario() -> list[tuple[str, Payload]]:
        hub, sock = Hub(max_frames=100), _Socket()
        viewer = hub.subscribe(3, sock.send, prologue=[], writer=sock)
        for i in range(30):
            sock.paused = 10 <= i < 20
            hub.publish(3, bytes([i]))
            await asyncio.sleep(0.005 if i == 19 else 0)
        sock.paused = False
        hub.end(3, "end")
        await asyncio.wait_for(viewer.wait(), 2)
        return sock.wire

    wire = asyncio.run(scenario())
    unwrapped = [p if kind == "asgi" else p[2:] for kind, p in wire]  # 2-byte frame header
    assert unwrapped == [*(bytes([i]) for i in range(30)), "end"]
    assert wire[0] == ("prepared", prepare(bytes([0])))
    assert {kind for kind, _ in wire[10:20]} == {"asgi"}


def test_a_late_joiner_gets_the_run_so_far_in_a_few_frames_then_the_live_ones() -> None:
    """After 500 live frames (160 kB of samples) a joiner gets them merged into three frames of
    at most 64 KiB, in order and without a gap (each with the last one's seq, so the next live
    frame follows), then the next live frames; a second joiner shares the same merged frames."""

    def frame(seq: int) -> bytes:
        columns = np.arange(4 * 20, dtype=np.float64).reshape(4, 20) + 1000 * seq
        return encode_frame(run_id=7, seq=seq, first_index=20 * seq, columns=columns)

    async def scenario() -> tuple[list[Payload], list[Payload]]:
        hub = Hub(max_frames=64)
        got: list[Payload] = []
        other: list[Payload] = []

        async def take(into: list[Payload], payload: Payload) -> None:
            into.append(payload)

        for seq in range(500):
            hub.publish(7, frame(seq))
        first = hub.subscribe(7, lambda p: take(got, p), prologue=["hello"])
        second = hub.subscribe(7, lambda p: take(other, p), prologue=[])
        for seq in range(500, 503):
            hub.publish(7, frame(seq))
            await asyncio.sleep(0)
        hub.end(7, "end")
        await asyncio.wait_for(first.wait(), 2)
        await asyncio.wait_for(second.wait(), 2)
        return got, other

    got, other = asyncio.run(scenario())
    assert got[0] == "hello" and got[-1] == "end"
    frames = [decode_frame(p) for p in got[1:-1] if isinstance(p, bytes)]
    assert [f.seq for f in frames] == [499, 499, 499, 500, 501, 502]
    history = frames[:3]
    assert history[0].first_index == 0 and sum(f.n_samples for f in history) == 500 * 20
    assert all(f.columns.size * 4 <= MERGED_BYTES for f in history)
    assert all(b.first_index == a.first_index + a.n_samples for a, b in pairwise(frames))
    everything = np.concatenate([f.columns for f in frames], axis=1)
    expected = np.concatenate([decode_frame(frame(s)).columns for s in range(503)], axis=1)
    assert np.array_equal(everything, expected)
    assert other[:3] == got[1:4]
