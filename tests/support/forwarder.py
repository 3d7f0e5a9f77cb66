"""A load balancer in miniature: a TCP forwarder on 127.0.0.1 whose target can be switched.

Every connection it accepts is piped, byte for byte, to the port it targets at that moment.
:meth:`Forwarder.retarget` changes the target for new connections; :meth:`Forwarder.cut` drops
the connections that are open (both sides), as a balancer failing a backend over does. When the
backend goes away (a killed server), the client's side is closed too. It runs in a thread with
its own event loop, so tests of any kind (sync or async) can use it.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
from collections.abc import Coroutine
from types import TracebackType
from typing import Any, TypeVar

from tests.support.live import OnLocalhost

CHUNK_BYTES = 64 * 1024
T = TypeVar("T")


class _Pipe:
    """One accepted connection and its upstream, copied both ways until either side ends."""

    def __init__(self, client: asyncio.StreamWriter, upstream: asyncio.StreamWriter) -> None:
        self.client, self.upstream = client, upstream

    def cut(self) -> None:
        """Drop both sides at once (no goodbye on either)."""
        self.client.transport.abort()
        self.upstream.transport.abort()


async def _copy(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
    with contextlib.suppress(ConnectionError, OSError):
        while chunk := await reader.read(CHUNK_BYTES):
            writer.write(chunk)
            await writer.drain()
    writer.close()


class Forwarder(OnLocalhost):
    """Listens on ``port`` (127.0.0.1, chosen by the kernel) and forwards to ``target_port``."""

    def __init__(self, target_port: int) -> None:
        self.target_port = target_port
        self._pipes: set[_Pipe] = set()
        self._tasks: set[asyncio.Task[None]] = set()
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(
            target=self._loop.run_forever, name="tcp-forwarder", daemon=True
        )
        self._thread.start()
        self._server = self._call(asyncio.start_server(self._accept, "127.0.0.1", 0))
        self.port: int = self._server.sockets[0].getsockname()[1]

    def _call(self, coro: Coroutine[Any, Any, T]) -> T:
        return asyncio.run_coroutine_threadsafe(coro, self._loop).result(timeout=30)

    async def _accept(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            up_reader, up_writer = await asyncio.open_connection("127.0.0.1", self.target_port)
        except OSError:
            writer.transport.abort()  # nothing listens there: the client sees a dropped link
            return
        pipe = _Pipe(writer, up_writer)
        self._pipes.add(pipe)
        try:
            await asyncio.gather(_copy(reader, up_writer), _copy(up_reader, writer))
        finally:
            self._pipes.discard(pipe)
            pipe.cut()

    def retarget(self, target_port: int) -> None:
        """Send new connections to ``target_port`` from now on (open ones stay where they are)."""
        self.target_port = target_port

    def cut(self) -> int:
        """Drop every open connection; returns how many there were."""

        async def cut_all() -> int:
            pipes = list(self._pipes)
            for pipe in pipes:
                pipe.cut()
            return len(pipes)

        return self._call(cut_all())

    def close(self) -> None:
        """Stop listening, drop what is open, end the thread and close the loop."""

        async def shut() -> None:
            self._server.close()
            for pipe in list(self._pipes):
                pipe.cut()
            await self._server.wait_closed()
            current = asyncio.current_task()
            rest = [t for t in asyncio.all_tasks() if t is not current]
            for task in rest:
                task.cancel()
            await asyncio.gather(*rest, return_exceptions=True)
            await asyncio.sleep(0.05)  # let aborted transports finish closing

        try:
            self._call(shut())
        finally:
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=10)
            self._loop.close()

    def __enter__(self) -> Forwarder:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
