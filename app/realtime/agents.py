"""The agents connected to this server process, and how to talk to them.

Other processes reach them through the stations' control channels (``app.realtime.control``);
which stations are connected anywhere, and idle, is the database's (``agent_db``)."""

from __future__ import annotations

import asyncio
import contextlib
import logging
from dataclasses import dataclass, field

from fastapi import WebSocket

from app.realtime.agent_messages import AgentCapabilities
from hardware.station import messages

log = logging.getLogger(__name__)
SEND_TIMEOUT_S = 5.0


@dataclass
class AgentConnection:
    """One live agent websocket, for one station; ``capabilities`` as its hello declared them
    (None when it declared none)."""

    station_id: int
    connection_id: str
    websocket: WebSocket
    run_id: int | None = None
    """The run this connection's agent executes (set when its ``run.assign`` is sent, cleared
    by its result, a cancel of the server's, or the connection's end); the database's
    ``stations.current_run_id`` is the lab's record, written only by ``runs.lifecycle``."""
    capabilities: AgentCapabilities | None = None
    welcomed: asyncio.Event = field(default_factory=asyncio.Event)
    """Set once the welcome is sent: nothing may overtake it."""
    lock: asyncio.Lock = field(default_factory=asyncio.Lock)
    _identify_waiters: list[asyncio.Future[messages.Message]] = field(
        default_factory=list, init=False, repr=False
    )

    @property
    def ready(self) -> bool:
        """Whether the welcome has been sent."""
        return self.welcomed.is_set()

    async def send(self, message: messages.Message) -> bool:
        """Send one JSON message; False (and the socket closed) if it cannot be delivered."""
        try:
            async with self.lock:
                await asyncio.wait_for(
                    self.websocket.send_text(messages.encode(message)), SEND_TIMEOUT_S
                )
        except Exception as err:
            log.warning("station %s: send failed (%s), closing", self.station_id, err)
            await self.close()
            return False
        return True

    async def identify(self, timeout_s: float) -> messages.Message | None:
        """Send ``station.identify``; the agent's ``station.identified`` reply, or None when
        none came within ``timeout_s`` [s] (an agent older than the message stays silent)."""
        waiter: asyncio.Future[messages.Message] = asyncio.get_running_loop().create_future()
        self._identify_waiters.append(waiter)
        try:
            if not await self.send({"type": "station.identify"}):
                return None
            return await asyncio.wait_for(waiter, timeout_s)
        except TimeoutError:
            return None
        finally:
            self._identify_waiters.remove(waiter)

    def identified(self, reply: messages.Message) -> None:
        """The agent's ``station.identified`` answers every identify request waiting for one."""
        for waiter in self._identify_waiters:
            if not waiter.done():
                waiter.set_result(reply)

    async def close(self, code: int = 1011, reason: str | None = None) -> None:
        """Close the socket, ignoring a socket that is already gone."""
        with contextlib.suppress(RuntimeError, OSError):
            await self.websocket.close(code=code, reason=reason)


class AgentRegistry:
    """Station id → its live connection (at most one; a newer one replaces an older one)."""

    def __init__(self) -> None:
        self._by_station: dict[int, AgentConnection] = {}

    def add(self, conn: AgentConnection) -> AgentConnection | None:
        """Register ``conn``; returns the connection it replaces, if any."""
        old = self._by_station.get(conn.station_id)
        self._by_station[conn.station_id] = conn
        return old

    def remove(self, conn: AgentConnection) -> bool:
        """Forget ``conn`` if it is still the station's current one."""
        if self._by_station.get(conn.station_id) is conn:
            del self._by_station[conn.station_id]
            return True
        return False

    def get(self, station_id: int) -> AgentConnection | None:
        """The station's live connection in this process, if any."""
        return self._by_station.get(station_id)

    def station_ids(self) -> set[int]:
        """Stations with a live agent in this process."""
        return set(self._by_station)
