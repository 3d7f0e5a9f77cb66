"""NxtDevice: a real NXT brick (or the virtual one) as a station :class:`Device`.

The brick runs the experiment itself: the on-brick runner (hardware/nxt/runner/PROTOCOL.md)
executes the control loop at the spec's Ts on the brick's 1 ms clock, and the PC only uploads the
parameters, keeps the heartbeat going, forwards the live batches and downloads the log. So any
Ts ≥ 1 ms is fine whatever the link (Bluetooth round trips are 30–150 ms, nxt-hardware.md §6).
With ``loop="pc"`` nothing is uploaded: the controller runs on the PC, one round trip per sample
(:mod:`hardware.nxt.pc_loop`), and a Ts below what the measured link can do is refused.

Lifecycle (one owner per brick): the link is opened lazily by :meth:`NxtDevice.connect` or the
first :meth:`NxtDevice.run`, which identify the brick (GETDEVICEINFO, GETFIRMWAREVERSION,
GETBATTERYLEVEL) and make sure the current runner version is on it (FINDFIRST; if missing,
compile it with nbc, cached, and upload it). A link that fails is closed and re-opened by the
next run. While connected and idle, a KEEPALIVE every :data:`KEEPALIVE_S` keeps the brick from
switching itself off (the firmware's 10-minute sleep timer) and refreshes the battery reading. All
blocking LCP I/O runs in worker threads (``asyncio.to_thread``), never on the event
loop. LCP and transport errors are translated at the boundary: inside they become
:class:`NxtDeviceError` (``raise … from err``), and :meth:`NxtDevice.run` turns that into a
``failed`` :class:`RunResult` with the reason. The motor is stopped in ``finally`` whatever
happens.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
from pathlib import Path
from typing import Final, Literal

from hardware.control.spec import MAX_ORDER, RunSpec
from hardware.nxt.brick import DEFAULT_TIMEOUT_S, Brick
from hardware.nxt.device_session import RunnerSession, RunnerSessionError
from hardware.nxt.errors import BrickFileNotFoundError, NxtError
from hardware.nxt.pc_loop import LinkTooSlowError, PcLoopSession, min_ts_ms_for, probe_link
from hardware.nxt.runner import protocol as rp
from hardware.nxt.runner.build import RunnerBuildError, runner_image
from hardware.station.device import (
    BatchCallback,
    Capabilities,
    DeviceInfo,
    RunResult,
    SampleBatch,
)
from hardware.transports.base import Transport, open_transport

CAPABILITIES: Final = Capabilities(max_order=MAX_ORDER, min_ts_ms=1, max_log_samples=rp.MAX_SAMPLES)
"""The runner executes orders up to 8 at any Ts ≥ 1 ms (the loop runs on the brick) and logs
up to its ``MAX_SAMPLES`` in the brick's memory."""
RECOVER_S: Final = 10.0
"""After a link loss mid-run, how long beyond the runner's watchdog to try to reconnect [s]."""
RECOVER_RETRY_S: Final = 0.25
"""Pause between reconnection attempts [s]."""
KEEPALIVE_S: Final = 60.0
"""Idle interval between KEEPALIVEs [s]; the brick's default sleep limit is 10 minutes."""
IDENTIFY_TONE: Final = (880, 300)
"""The identify beep: frequency [Hz] and duration [ms]."""
LoopMode = Literal["brick", "pc"]


class NxtDeviceError(RuntimeError):
    """The brick could not be reached, identified or driven; the message says why."""


class NxtDevice:
    """A brick at ``url`` (``tcp://…``, ``/dev/rfcomm0``, ``COM3``, ``usb``) implementing
    :class:`~hardware.station.device.Device`.

    ``name`` overrides the brick's own name in :meth:`info`; ``port`` is the motor output
    (0..2 = A..C); ``timeout_s`` [s] is the LCP reply timeout; ``watchdog_ms`` [ms] the runner's
    heartbeat bound; ``cache_dir`` holds the compiled runner; ``image`` replaces the compiled
    runner (tests, or a prebuilt .rxe); ``loop`` is ``"brick"`` (the runner) or ``"pc"`` (no
    upload, controller on the PC, slow Ts only); ``keepalive_s`` [s] the idle KEEPALIVE interval;
    ``recover_s`` [s] how long beyond the watchdog bound to try to get a link lost mid-run back.
    """

    def __init__(
        self,
        url: str,
        *,
        name: str | None = None,
        port: int = 0,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        watchdog_ms: int = rp.DEFAULT_WATCHDOG_MS,
        cache_dir: Path | None = None,
        image: bytes | None = None,
        loop: LoopMode = "brick",
        keepalive_s: float = KEEPALIVE_S,
        recover_s: float = RECOVER_S,
    ) -> None:
        """Remember the settings; no I/O until :meth:`connect` or :meth:`run`."""
        if not 0 <= port <= 2:
            raise ValueError("port must be 0, 1 or 2 (A, B, C)")
        if loop not in ("brick", "pc"):
            raise ValueError("loop must be 'brick' or 'pc'")
        self.loop, self.keepalive_s, self.recover_s = loop, keepalive_s, recover_s
        self._capabilities = CAPABILITIES
        self.url, self.port = url, port
        self.timeout_s, self.watchdog_ms = timeout_s, watchdog_ms
        self.cache_dir = cache_dir
        self._name = name
        self._image = image
        self._info = DeviceInfo("nxt", False, name or url, capabilities=CAPABILITIES)
        self._transport: Transport | None = None
        self._brick: Brick | None = None
        self._session: RunnerSession | None = None
        self._pc_started_s: float | None = None
        self._lock = asyncio.Lock()
        self._keeper: asyncio.Task[None] | None = None
        self.keepalives = 0
        """KEEPALIVEs sent while idle (diagnostics)."""
        self.uploads = 0
        """How many times this device uploaded the runner (diagnostics)."""

    # ------------------------------------------------------------------ Device protocol

    def info(self) -> DeviceInfo:
        """Kind ``nxt``, name, firmware ``x.yy`` and battery [mV] as last read (no I/O)."""
        return self._info

    @property
    def connected(self) -> bool:
        """True while a link to the brick is open (derived: a failed link is closed)."""
        return self._brick is not None

    async def connect(self) -> DeviceInfo:
        """Open the link if needed, identify the brick and ensure the runner; NxtDeviceError."""
        async with self._lock:
            await asyncio.to_thread(self._ensure_connected)
        self._start_keeper()
        return self._info

    async def run(
        self,
        spec: RunSpec,
        run_id: int,
        on_batch: BatchCallback,
        cancel_event: asyncio.Event,
    ) -> RunResult:
        """Execute ``spec`` on the brick's runner and return the downloaded log.

        ``on_batch`` is called on the event loop with each live batch (best effort: indices
        may have gaps when the brick's 5-deep live queue overflowed, never overlaps).
        ``cancel_event`` aborts the run (outcome ``stopped``, reason ``cancelled``). Link or
        protocol failures give outcome ``failed`` with the reason. The motor is at power 0
        afterwards.
        """
        if spec.controller.order > CAPABILITIES.max_order:
            return RunResult.failed(f"controller order above {CAPABILITIES.max_order}")
        if spec.ts_ms < CAPABILITIES.min_ts_ms:
            return RunResult.failed(f"Ts below {CAPABILITIES.min_ts_ms} ms")
        self._start_keeper()
        loop = asyncio.get_running_loop()

        def emit(batch: SampleBatch) -> None:
            loop.call_soon_threadsafe(on_batch, batch)

        cancel = threading.Event()
        relay = asyncio.create_task(_relay(cancel_event, cancel), name=f"nxt-cancel-{run_id}")
        try:
            async with self._lock:
                return await asyncio.to_thread(self._run_blocking, spec, emit, cancel)
        except NxtDeviceError as err:
            return RunResult.failed(str(err))
        finally:
            cancel.set()  # also when this task is cancelled: the worker aborts the run
            relay.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await relay

    async def safe_stop(self) -> None:
        """Motor power 0 (no-reply) and STOPPROGRAM; a dead link or no program is ignored."""
        brick = self._brick
        if brick is not None:
            await asyncio.to_thread(self._stop_motor, brick, True)

    async def identify(self) -> str:
        """Beep (:data:`IDENTIFY_TONE`) so that people in the lab find this brick.

        During a run the tone goes out as a no-reply PLAYTONE beside the run's traffic (harmless
        to the runner); otherwise the link is opened if needed and the brick must acknowledge
        it. Raises :class:`NxtDeviceError` when the brick cannot be reached.
        """
        brick = self._brick
        if self._lock.locked() and brick is not None:
            await asyncio.to_thread(self._beep, brick, False)
            return "beeped (a run is going)"
        async with self._lock:
            await asyncio.to_thread(lambda: self._beep(self._live_brick(), True))
        self._start_keeper()
        return "beeped"

    async def close(self) -> None:
        """Stop the motor and close the link (the next run re-opens it)."""
        keeper, self._keeper = self._keeper, None
        if keeper is not None:
            keeper.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await keeper
        await self.safe_stop()
        async with self._lock:
            await asyncio.to_thread(self._disconnect)

    def _start_keeper(self) -> None:
        if self._keeper is None or self._keeper.done():
            self._keeper = asyncio.create_task(self._keep_alive(), name=f"nxt-keepalive {self.url}")

    async def _keep_alive(self) -> None:
        """Every ``keepalive_s`` while connected and not running: KEEPALIVE and battery."""
        while True:
            await asyncio.sleep(self.keepalive_s)
            if self._lock.locked() or self._brick is None:
                continue  # a run is going (its own traffic keeps the brick awake) or no link
            async with self._lock:
                await asyncio.to_thread(self._keep_alive_blocking)

    # ------------------------------------------------------------------ worker-thread side

    def _keep_alive_blocking(self) -> None:
        brick = self._brick
        if brick is None:
            return
        try:
            brick.keep_alive()
        except NxtError:
            self._disconnect()  # the next run re-connects
            return
        self.keepalives += 1
        self._refresh_battery(brick)

    def _beep(self, brick: Brick, acknowledged: bool) -> None:
        try:
            brick.play_tone(*IDENTIFY_TONE, require_reply=acknowledged)
        except NxtError as err:
            if acknowledged:  # no run owns the link: drop it, the next use re-opens it
                self._disconnect()
            raise NxtDeviceError(f"the brick at {self.url} did not beep: {err}") from err

    def _run_blocking(
        self, spec: RunSpec, emit: BatchCallback, cancel: threading.Event
    ) -> RunResult:
        if self.loop == "pc":
            return self._run_pc_loop(spec, emit, cancel)
        try:
            session = RunnerSession(
                self._live_brick(),
                spec,
                port=self.port,
                emit=emit,
                cancel=cancel,
                watchdog_ms=self.watchdog_ms,
            )
        except rp.ProtocolError as err:
            return RunResult.failed(f"the runner cannot execute this spec: {err}")
        self._session = session
        try:
            try:
                result = session.execute()
            except NxtError as err:
                if not session.started:
                    raise
                result = self._resume(session, err)
            finally:
                self._stop_motor(session.brick, not session.clean)
            self._refresh_battery(session.brick)
            return result
        except RunnerSessionError as err:
            return RunResult.failed(f"runner protocol: {err}")
        except rp.ProtocolError as err:
            return RunResult.failed(f"malformed message or log from the runner: {err}")
        except NxtError as err:
            self._disconnect()
            raise NxtDeviceError(f"link to the brick at {self.url} failed: {err}") from err
        finally:
            self._session = None

    @property
    def run_started_s(self) -> float | None:
        """When the current run's t = 0 was (monotonic [s]): the runner's start on the brick, or
        the PC loop's; None while the run is being set up, or between runs. The camera's run
        clock: its pictures are the run's from the brick's t = 0, in step with the samples."""
        session = self._session
        return session.started_s if session is not None else self._pc_started_s

    def _resume(self, session: RunnerSession, lost: NxtError) -> RunResult:
        """Re-open the link lost mid-run and let the session collect the run's log.

        Tries until the runner's watchdog bound plus ``recover_s`` have passed (the runner
        stops the motor by itself at the bound and keeps its log); re-raises ``lost`` if the
        brick does not come back in that time.
        """
        self._disconnect()
        deadline = time.monotonic() + self.watchdog_ms / 1000.0 + self.recover_s
        while True:
            try:
                self._ensure_connected()
                assert self._brick is not None
                return session.resume(self._brick, str(lost))
            except (NxtDeviceError, NxtError):
                self._disconnect()
                if time.monotonic() >= deadline:
                    raise lost from None
                time.sleep(RECOVER_RETRY_S)

    def _run_pc_loop(
        self, spec: RunSpec, emit: BatchCallback, cancel: threading.Event
    ) -> RunResult:
        session = PcLoopSession(self._live_brick(), spec, port=self.port, emit=emit, cancel=cancel)
        self._pc_started_s = time.monotonic()  # the loop's t = 0 is the PC's: about now
        try:
            result = session.execute()
        except LinkTooSlowError as err:
            return RunResult.failed(str(err))
        except NxtError as err:
            self._stop_motor(session.brick, False)
            self._disconnect()
            raise NxtDeviceError(f"link to the brick at {self.url} failed: {err}") from err
        finally:
            self._pc_started_s = None
        self._refresh_battery(session.brick)
        return result

    def _live_brick(self) -> Brick:
        """The connected brick, re-connecting once if the old link no longer answers."""
        if self._brick is not None:
            try:
                self._brick.keep_alive()  # also resets the brick's sleep timer
            except NxtError:
                self._disconnect()
        self._ensure_connected()
        assert self._brick is not None
        return self._brick

    def _ensure_connected(self) -> None:
        if self._brick is not None:
            return
        try:
            transport = open_transport(self.url)
        except NxtError as err:
            raise NxtDeviceError(f"cannot open {self.url}: {err}") from err
        try:
            brick = Brick(transport, timeout_s=self.timeout_s)
            version = brick.get_firmware_version()
            device = brick.get_device_info()
            battery_mv = brick.get_battery_level_mv()
            if self.loop == "pc":
                self._capabilities = Capabilities(
                    max_order=MAX_ORDER, min_ts_ms=min_ts_ms_for(probe_link(brick, self.port))
                )
            else:
                self._ensure_runner(brick)
        except (NxtError, RunnerBuildError) as err:
            transport.close()
            raise NxtDeviceError(f"cannot set up the brick at {self.url}: {err}") from err
        except BaseException:
            transport.close()
            raise
        firmware = f"{version.firmware_major}.{version.firmware_minor:02d}"
        self._info = DeviceInfo(
            "nxt", False, self._name or device.name, firmware, battery_mv, self._capabilities
        )
        self._transport, self._brick = transport, brick

    def _ensure_runner(self, brick: Brick) -> None:
        """Upload the runner unless exactly this one (its name holds the source's digest) is on
        the brick; an upload also deletes older runners (other ``nxr*.rxe``) to free flash."""
        programs = brick.list_files("*.rxe")
        if programs.get(rp.RUNNER_FILENAME, 0) > 0:
            return
        if self._image is None:
            self._image = runner_image(self.cache_dir)
        for name in programs:
            if name.startswith(rp.RUNNER_PREFIX) and name != rp.RUNNER_FILENAME:
                with contextlib.suppress(BrickFileNotFoundError):
                    brick.delete(name)
        brick.upload(rp.RUNNER_FILENAME, self._image)
        self.uploads += 1

    def _refresh_battery(self, brick: Brick) -> None:
        with contextlib.suppress(NxtError):
            mv = brick.get_battery_level_mv()
            info = self._info
            self._info = DeviceInfo(
                info.kind, info.simulated, info.name, info.firmware, mv, info.capabilities
            )

    def _stop_motor(self, brick: Brick, stop_program: bool) -> None:
        """Power 0 on the port, then STOPPROGRAM if asked; link errors are swallowed."""
        with contextlib.suppress(NxtError):
            brick.set_output_state(self.port, 0)
        if stop_program:
            with contextlib.suppress(NxtError):
                brick.stop_program()

    def _disconnect(self) -> None:
        transport, self._transport, self._brick = self._transport, None, None
        if transport is not None:
            with contextlib.suppress(NxtError, OSError):
                transport.close()


async def _relay(source: asyncio.Event, target: threading.Event) -> None:
    """Set the worker's ``target`` once the loop's ``source`` is set."""
    await source.wait()
    target.set()
