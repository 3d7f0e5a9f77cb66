"""runner.nxc emulated in Python on the virtual brick (hardware/nxt/runner/PROTOCOL.md).

The emulation speaks the runner's mailbox protocol exactly (parameter sets with checksums, acks
on outbox 10, status messages, live batches on outbox 11, the heartbeat watchdog, the 120 s idle
exit, the log file), but computes each sample with :class:`ControllerRuntime` (float64) on a
:class:`RunSpec` rebuilt from the received tables, so a run on a virtual brick equals
:func:`hardware.sim.loop.simulate` of the same spec on an identically seeded plant. Samples are
taken exactly on the Ts grid of the brick's 1 ms clock, so every ``late`` is 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Final, Protocol

import numpy as np

from hardware.control.references import Chirp, Pulse, Ramp, Reference, Sine, Step
from hardware.control.runtime import ControllerRuntime
from hardware.control.spec import Limits, LtiController, RunSpec
from hardware.nxt.runner import protocol as rp
from hardware.nxt.runner.protocol import Reason, State
from hardware.nxt.runner.replies import encode_log, log_size_bytes
from hardware.sim.vbrick_fs import OK, FlashFileSystem
from hardware.sim.vbrick_mailbox import Mailboxes

IDLE_TIMEOUT_MS: Final = 120_000
LIVE_FLUSH_CHARS: Final = 40
_OUT_STATUS, _OUT_LIVE = rp.STATUS_OUTBOX, rp.LIVE_OUTBOX


class RunnerHost(Protocol):
    """What the emulation needs from the brick it runs on."""

    mailboxes: Mailboxes
    fs: FlashFileSystem

    def rotation_count(self, port: int) -> int:
        """MotorRotationCount of ``port`` [deg]."""
        ...

    def drive(self, port: int, power_pct: int) -> None:
        """OnFwdEx(port, power, RESET_NONE); power 0 brakes (Off)."""
        ...

    def rezero_at_rest(self, port: int) -> None:
        """Re-align the plant with a run start if its motor is at rest (counts are kept)."""
        ...

    def end_program(self) -> None:
        """The program's main task returns."""
        ...


def _uint(text: str) -> int | None:
    """A non-negative decimal ≤ 2³¹−1 (runner.nxc parse_uint), or None."""
    if not text or not text.isascii() or not text.isdigit() or int(text) > rp.MAX_INT:
        return None
    return int(text)


def check_tables(ints: list[int], n_sets: int, verified: list[bool]) -> bool:
    """runner.nxc check_spec: sets 0..n_sets−1 verified and the integer table in range."""
    if not 1 <= n_sets <= rp.MAX_SETS or not all(verified[:n_sets]):
        return False
    bounds = [(1, 1000), (1, rp.MAX_SAMPLES), (1, 100), (0, rp.MAX_INT), (0, 8)]
    bounds += [(rp.MIN_WATCHDOG_MS, rp.MAX_WATCHDOG_MS), (0, 2), (0, rp.KIND_PULSE2)]
    kind, anything = ints[rp.I_KIND], (-rp.MAX_INT - 1, rp.MAX_INT)
    if kind in (rp.KIND_CODES["pulse"], rp.KIND_PULSE2):
        bounds += [anything, (0, 999), anything, (1, rp.MAX_INT)]
    elif kind == rp.KIND_CODES["sine"]:
        bounds += [anything] + [(0, rp.PHASE_UNITS - 1)] * 3
    elif kind == rp.KIND_CODES["chirp"]:
        bounds += [anything, (0, 999), anything, (1, rp.MAX_INT), (0, rp.MAX_INT), (1, rp.MAX_INT)]
        bounds += [(0, rp.PHASE_UNITS - 1)] * 6
    return all(lo <= v <= hi for v, (lo, hi) in zip(ints, bounds, strict=False))


def tables_to_spec(ints: list[int], floats: list[float]) -> RunSpec:
    """The :class:`RunSpec` the runner's tables describe (inverse of ``spec_tables``).

    Exact for the controller (float32 values), for step and pulse references with float32
    levels and timing in whole µs, and for chirps with float32 amplitude and offset, the delay in
    whole µs, the sweep in whole ms and the frequencies in whole µHz (the runner does not read
    those four slots: they are there for this). Ramp delays and sine frequencies are rebuilt
    from their integer encodings. Raises ValueError on tables the check let through but no spec
    can hold.
    """
    ts, n, n_states = ints[rp.I_TS], ints[rp.I_N], ints[rp.I_ORDER]
    d_s = ints[rp.I_DMS] / 1000.0
    f = np.array(floats[: 5 + n_states * (n_states + 5)], dtype=np.float64)
    c_end = 5 + n_states
    a_end = c_end + n_states * n_states
    b_end = a_end + 2 * n_states
    controller = LtiController(
        f[a_end - n_states * n_states : a_end].reshape(n_states, n_states),
        f[a_end:b_end].reshape(n_states, 2),
        f[5:c_end].reshape(1, n_states),
        f[3:5].reshape(1, 2),
        f[b_end : b_end + n_states].reshape(n_states, 1),
        f[b_end + n_states : b_end + 2 * n_states],
    )
    limits = Limits(u_max=ints[rp.I_UMAX], max_angle_deg=float(ints[rp.I_MAXANG]))
    return RunSpec(ts, n * ts / 1000.0, _reference(ints, floats, d_s), controller, limits)


def _reference(ints: list[int], floats: list[float], d_s: float) -> Reference:
    kind, off, on = ints[rp.I_KIND], floats[0], floats[1]
    if kind == 0:
        return Step(on - off, d_s, off)
    if kind in (1, rp.KIND_PULSE2):
        width_s, period_s = ints[rp.I_P2] / 1e6, ints[rp.I_P3] / 1e6
        odd = floats[2] - off if kind == rp.KIND_PULSE2 else None
        return Pulse(on - off, width_s, period_s, _delay_s(ints), off, odd)
    if kind == 4:
        f0_hz, f1_hz = ints[rp.I_F0] / 1e6, ints[rp.I_F1] / 1e6
        return Chirp(on, f0_hz, f1_hz, ints[rp.I_P3] / 1000.0, _delay_s(ints), off)
    if kind == 2:
        slope_per_s = floats[2] * 1000.0
        delay_s = d_s - (on - off) / slope_per_s if slope_per_s else d_s
        return Ramp(slope_per_s, delay_s, off)
    cycles = (ints[rp.I_P2] * rp.PHASE_UNITS + ints[rp.I_P3]) / rp.PHASE_UNITS**2
    phase_rad = 2 * math.pi * ints[rp.I_P1] / rp.PHASE_UNITS
    return Sine(on, cycles * 1000.0 / ints[rp.I_TS], phase_rad, off)


def _delay_s(ints: list[int]) -> float:
    """The delay of a pulse or chirp [s]: ``d_ms`` less the µs in slot 9."""
    return (ints[rp.I_DMS] * 1000 - ints[rp.I_P1]) / 1e6


@dataclass
class _Run:
    runtime: ControllerRuntime
    port: int
    watchdog_ms: int
    handle: int
    y0: int
    next_ms: int
    last_hb_ms: int
    samples: list[tuple[float, int, int, int]] = field(default_factory=list)


class RunnerEmulation:
    """One execution of the runner (``protocol.RUNNER_FILENAME``) on ``host`` from ``now_ms``."""

    def __init__(self, host: RunnerHost, now_ms: int) -> None:
        """Start in state IDLE and announce it (``V1:0 0 0 0``) on the status outbox."""
        self._host = host
        self.state, self.reason, self.k, self.max_late = State.IDLE, Reason.NONE, 0, 0
        self._ints = [0] * rp.N_INT
        self._floats = [0.0] * rp.N_FLT
        self._verified = [False] * rp.MAX_SETS
        self._set: list[str] = []
        self._set_bad = False
        self._last_msg_ms = now_ms
        self._run: _Run | None = None
        self._live = ""
        self._send_status()

    def next_due_ms(self) -> int:
        """The next brick time [ms] at which :meth:`on_time` has work to do."""
        if self._run is not None:
            return self._run.next_ms
        return self._last_msg_ms + IDLE_TIMEOUT_MS + 1

    def on_time(self, now_ms: int) -> None:
        """Take a due sample, or leave the program after 120 s without any message."""
        if self._run is not None:
            if now_ms >= self._run.next_ms:
                self._sample(self._run, now_ms)
        elif now_ms - self._last_msg_ms > IDLE_TIMEOUT_MS:
            self._host.end_program()

    def on_message(self, now_ms: int) -> None:
        """Read the inboxes as the runner's loops do: control always, parameters unless running."""
        boxes = self._host.mailboxes
        while (control := boxes.take_text(rp.CONTROL_INBOX)) is not None:
            self._control(control, now_ms)
        while self._run is None and (param := boxes.take_text(rp.PARAM_INBOX)) is not None:
            self._last_msg_ms = now_ms
            if self.state == State.IDLE:
                self._param(param, now_ms)

    def abandon(self) -> None:
        """The program is stopped from outside: close the log as it stands, without a trailer."""
        run, self._run = self._run, None
        if run is not None:
            spec = run.runtime.spec
            log = encode_log(spec.ts_ms, spec.n_samples, run.samples, Reason.NONE)
            self._host.fs.write(run.handle, log[: -rp.LOG_RECORD_BYTES])
            self._host.fs.close(run.handle)

    def _send_status(self) -> None:
        text = f"V{rp.RUNNER_VERSION}:{int(self.state)} {int(self.reason)} {self.k} {self.max_late}"
        self._host.mailboxes.put_text(_OUT_STATUS, text)

    def _control(self, message: str, now_ms: int) -> None:
        self._last_msg_ms = now_ms
        if message.startswith(rp.HEARTBEAT) and self._run is not None:
            self._run.last_hb_ms = now_ms
        elif message.startswith(rp.QUERY):
            self._send_status()
        elif message.startswith(rp.ABORT):
            if self._run is not None:
                self.reason = Reason.ABORTED  # takes effect at the next sample deadline
            else:
                self._host.end_program()

    def _param(self, message: str, now_ms: int) -> None:
        tag = message[:1]
        if tag in ("I", "F", "i", "f"):
            self._write(message)
        elif tag == "S":
            self._set_end(message)
        elif tag == "G":
            self._go(message, now_ms)

    def _write(self, message: str) -> None:
        if message[0].islower():
            self._set, self._set_bad = [], False
        self._set.append(message)
        head, sep, body = message[1:].partition(":")
        offset = _uint(head)
        if not sep or offset is None or not self._store(message[0].upper(), offset, body):
            self._set_bad = True

    def _store(self, table: str, offset: int, body: str) -> bool:
        target: list[int] | list[float] = self._ints if table == "I" else self._floats
        try:
            for i, token in enumerate(body.split(" ")):
                if offset + i >= len(target):
                    return False
                if table == "I":
                    self._ints[offset + i] = rp.decode_int(token, "value")
                else:
                    self._floats[offset + i] = rp.decode_float(token)
        except rp.ProtocolError:
            return False
        return True

    def _set_end(self, message: str) -> None:
        head, _, rest = message[1:].partition(":")
        count_text, _, sum_text = rest.partition(" ")
        g, count, given = _uint(head), _uint(count_text), _uint(sum_text)
        mine, got = rp.checksum(self._set), len(self._set)
        if g is not None and count is not None and given is not None and g < rp.MAX_SETS:
            ok = not self._set_bad and count == got and given == mine
            self._verified[g] = ok
            reply = f"A{g}:{mine}" if ok else f"N{g}:{got} {mine}"
            self._host.mailboxes.put_text(_OUT_STATUS, reply)
        self._set, self._set_bad = [], False

    def _go(self, message: str, now_ms: int) -> None:
        n_sets = _uint(message[1:])
        spec: RunSpec | None = None
        if n_sets is not None and check_tables(self._ints, n_sets, self._verified):
            try:
                spec = tables_to_spec(self._ints, self._floats)
            except ValueError:
                spec = None
        if spec is None:
            self.reason = Reason.BAD_SPEC
            self._send_status()
            self.reason = Reason.NONE
            return
        self._start(spec, now_ms)

    def _start(self, spec: RunSpec, now_ms: int) -> None:
        fs, port = self._host.fs, self._ints[rp.I_PORT]
        fs.delete(rp.LOG_FILENAME)
        status, handle = fs.open_write(rp.LOG_FILENAME, log_size_bytes(spec.n_samples))
        self.k, self.max_late, self._live = 0, 0, ""
        if status != OK:
            self.state, self.reason = State.DONE, Reason.LOG_FILE
            self._send_status()
            return
        self.state, self.reason = State.RUNNING, Reason.NONE
        self._send_status()
        self._host.rezero_at_rest(port)
        y0 = self._host.rotation_count(port)
        watchdog_ms = self._ints[rp.I_HB]
        runtime = ControllerRuntime(spec)
        self._run = _Run(runtime, port, watchdog_ms, handle, y0, now_ms, now_ms)
        self._sample(self._run, now_ms)

    def _sample(self, run: _Run, now_ms: int) -> None:
        if now_ms - run.last_hb_ms > run.watchdog_ms:
            self.reason = Reason.WATCHDOG
        if self.reason != Reason.NONE:
            self._finish(run)
            return
        late = now_ms - run.next_ms
        self.max_late = max(self.max_late, late)
        y = self._host.rotation_count(run.port) - run.y0
        runtime = run.runtime
        sample = runtime.step(runtime.time_of(self.k), float(y))
        if runtime.outcome == "stopped":
            max_angle = runtime.spec.limits.max_angle_deg
            self.reason = Reason.MAX_ANGLE if abs(y) > max_angle else Reason.NONFINITE
        self._host.drive(run.port, sample.u if self.reason == Reason.NONE else 0)
        run.samples.append((sample.r, y, sample.u, late))
        self._live_add(y, sample.u)
        self.k += 1
        if self.reason == Reason.NONE and self.k >= runtime.n_samples:
            self.reason = Reason.COMPLETED
        run.next_ms += runtime.spec.ts_ms
        if self.reason != Reason.NONE:
            self._finish(run)

    def _live_add(self, y: int, u: int) -> None:
        self._live = f"B{self.k}:" if not self._live else self._live + " "
        self._live += f"{y},{u}"
        if len(self._live) > LIVE_FLUSH_CHARS:
            self._flush_live()

    def _flush_live(self) -> None:
        if self._live:
            self._host.mailboxes.put_text(_OUT_LIVE, self._live)
        self._live = ""

    def _finish(self, run: _Run) -> None:
        self._host.drive(run.port, 0)
        self._flush_live()
        spec = run.runtime.spec
        log = encode_log(spec.ts_ms, spec.n_samples, run.samples, self.reason)
        self._host.fs.write(run.handle, log)
        self._host.fs.close(run.handle)
        self._run = None
        self.state = State.DONE
        self._send_status()
