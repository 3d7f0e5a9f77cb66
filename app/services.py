"""The server process's long-lived parts, as one typed object the routes depend on.

``create_app`` builds one :class:`Services`; the routes get it with ``ServicesDep`` (the
websocket endpoints with :func:`services_of`). The lifespan starts it (:meth:`Services.start`)
and stops it. What only the lab's leader process runs — the dispatcher, the twin runner and
the health checks — starts and stops with leadership (``app.scheduling.leader``).
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable, Coroutine
from dataclasses import dataclass, field
from typing import Annotated, Any

from fastapi import Depends, Request
from fastapi.templating import Jinja2Templates
from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from app.core.settings import Settings
from app.lti.grade_poster import GradePoster
from app.realtime.agents import AgentRegistry
from app.realtime.bus import EventBus, LocalBus, Unsubscribe
from app.realtime.camera import CameraRelay
from app.realtime.camera_record import Recorder
from app.realtime.control import StationControl
from app.realtime.hub import Hub
from app.realtime.live import LiveRuns
from app.realtime.wall import LabWall
from app.runs.transitions import Transitions
from app.runs.twin_runner import TwinRunner
from app.scheduling import queue_push
from app.scheduling.dispatcher import Dispatcher
from app.scheduling.forecast import Estimate
from app.scheduling.forecast_feed import WAIT_S, ForecastFeed
from app.scheduling.leader import Leadership
from app.stations.feed import StationFeed
from app.stations.health_monitor import HealthMonitor

log = logging.getLogger(__name__)


@dataclass
class Services:
    """Everything a request may need beyond its database session (see the module)."""

    settings: Settings
    engine: Engine
    sessions: sessionmaker[Session]
    templates: Jinja2Templates
    bus: EventBus
    hub: Hub
    live: LiveRuns
    agents: AgentRegistry
    control: StationControl
    transitions: Transitions
    dispatcher: Dispatcher
    twins: TwinRunner
    health: HealthMonitor
    grade_poster: GradePoster
    wall: LabWall
    station_feed: StationFeed
    forecasts: ForecastFeed
    leadership: Leadership
    server_id: str
    waker: _Wake
    """The dispatcher's wake-up (see :meth:`wake`)."""
    camera: CameraRelay
    """The stations' video (``app.realtime.camera``)."""
    _loop: asyncio.AbstractEventLoop | None = None
    _tasks: set[asyncio.Task[Any]] = field(default_factory=set)
    _unsubscribe: list[Unsubscribe] = field(default_factory=list)

    @classmethod
    def build(
        cls,
        *,
        settings: Settings,
        engine: Engine,
        sessions: sessionmaker[Session],
        templates: Jinja2Templates,
        bus: EventBus,
    ) -> Services:
        """Wire the parts together (nothing runs until :meth:`start`)."""
        hub = Hub(max_frames=settings.viewer_queue_frames)
        live = LiveRuns(hub=hub, bus=bus)
        forecasts = ForecastFeed(max_age_s=3 * settings.dispatch_interval_s + 1)
        live.queue_listeners += [queue_push.QueueRelay(hub), forecasts.update]
        control = StationControl(bus)
        wake = _Wake(bus)
        transitions = Transitions(sessions=sessions, live=live, settings=settings, wake=wake)
        dispatcher = Dispatcher(
            sessions=sessions,
            control=control,
            transitions=transitions,
            live=live,
            settings=settings,
        )
        twins = TwinRunner(
            sessions=sessions, live=live, transitions=transitions, bus=bus, settings=settings
        )
        health = HealthMonitor(sessions=sessions, settings=settings, wake=wake)
        wake.listeners += [dispatcher.wake, twins.wake]
        services = cls(
            settings=settings,
            engine=engine,
            sessions=sessions,
            templates=templates,
            bus=bus,
            hub=hub,
            live=live,
            agents=AgentRegistry(),
            control=control,
            transitions=transitions,
            dispatcher=dispatcher,
            twins=twins,
            health=health,
            grade_poster=GradePoster(sessions, tick_s=settings.lti_grade_interval_s),
            wall=LabWall(hub=hub, live=live, sessions=sessions, settings=settings),
            station_feed=StationFeed(hub=hub, sessions=sessions, settings=settings),
            forecasts=forecasts,
            leadership=Leadership(
                engine,
                poll_s=settings.leader_poll_s,
                on_lead=lambda: services._lead(),
                on_step_down=lambda: services._step_down(),
            ),
            server_id=settings.process_name,
            waker=wake,
            camera=CameraRelay(bus, recorder=Recorder(sessions, settings.var_dir / "video")),
        )
        return services

    async def start(self) -> None:
        """Connect the bus, listen, and (if this process leads) dispatch."""
        self._loop = asyncio.get_running_loop()
        await self.bus.start()
        await self.live.start()
        await self.waker.start()
        if self.settings.start_dispatcher:
            await self.leadership.start()

    async def stop(self) -> None:
        """Stop in the reverse order; the engine is disposed last."""
        await self.wall.stop()
        await self.station_feed.stop()
        await self.leadership.stop()
        await self.control.stop()
        await self.waker.stop()
        await self.camera.stop()
        await self.live.stop()
        for task in list(self._tasks):
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        await self.bus.stop()
        self.engine.dispose()

    async def _lead(self) -> None:
        self.dispatcher.start()
        await self.twins.start()
        self.health.start()
        self.grade_poster.start()

    async def _step_down(self) -> None:
        await self.grade_poster.stop()
        await self.health.stop()
        await self.twins.stop()
        await self.dispatcher.stop()

    def wake(self) -> None:
        """Ask the lab's dispatcher (and twin runner) for a pass soon, on whichever process
        leads (call on the event loop)."""
        self.waker()

    def call_soon(self, callback: Callable[..., object], *args: object) -> None:
        """Run ``callback(*args)`` on the event loop, from a worker thread (a sync route)."""
        assert self._loop is not None, "Services.start() was not awaited"
        self._loop.call_soon_threadsafe(callback, *args)

    def queue_estimates(self, run_ids: set[int]) -> dict[int, Estimate] | None:
        """From a worker thread: the leader's estimates of these queued runs from its first
        pass that knows them (see ``forecast_feed``); None when there is none to wait for."""
        if self._loop is None or not run_ids or not self.forecasts.fresh():
            return None
        pending = asyncio.run_coroutine_threadsafe(self.forecasts.wait_for(run_ids), self._loop)
        try:
            return pending.result(WAIT_S + 1)
        except TimeoutError:
            pending.cancel()
            return None

    def background(self, coro: Coroutine[Any, Any, Any]) -> None:
        """Run ``coro`` as a task of the event loop, from a worker thread; kept until done."""
        self.call_soon(self._spawn, coro)

    def _spawn(self, coro: Coroutine[Any, Any, Any]) -> None:
        task = asyncio.ensure_future(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)


class _Wake:
    """The dispatcher's wake-up: this process's listeners at once, the other processes' over
    the bus channel ``wake`` (only the leader's dispatcher is running to hear it)."""

    def __init__(self, bus: EventBus) -> None:
        self.bus = bus
        self.shared = not isinstance(bus, LocalBus)
        self.listeners: list[Callable[[], None]] = []
        self._unsubscribe: Unsubscribe | None = None
        self._pending: asyncio.Task[None] | None = None
        self._again = False

    async def start(self) -> None:
        if self.shared:
            self._unsubscribe = await self.bus.subscribe("wake", lambda _m: self._local())

    async def stop(self) -> None:
        if self._unsubscribe is not None:
            await self._unsubscribe()
        if self._pending is not None:
            await asyncio.gather(self._pending, return_exceptions=True)

    def __call__(self) -> None:
        self._local()
        if self.shared:
            # One publish in flight at a time, and one more after it if asked meanwhile (what
            # asked may have been committed after the leader's pass for the first began).
            self._again = True
            if self._pending is None or self._pending.done():
                self._pending = asyncio.ensure_future(self._publish())

    async def _publish(self) -> None:
        while self._again:
            self._again = False
            await self.bus.publish("wake", b"")

    def _local(self) -> None:
        for listener in self.listeners:
            listener()


def services_of(app: object) -> Services:
    """The :class:`Services` of a FastAPI application (``request.app``, ``websocket.app``)."""
    services = getattr(getattr(app, "state", None), "services", None)
    assert isinstance(services, Services), "not an nxtlab application"
    return services


def get_services(request: Request) -> Services:
    """The application's services (a route dependency)."""
    return services_of(request.app)


ServicesDep = Annotated[Services, Depends(get_services)]
