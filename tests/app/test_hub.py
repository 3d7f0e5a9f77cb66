"""Live fan-out: bounded queues, drop-oldest, late joiners, and a stalled viewer delays nobody."""

from __future__ import annotations

import asyncio

from app.realtime.hub import Hub, Payload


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
