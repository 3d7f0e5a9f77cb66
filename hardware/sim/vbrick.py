"""The virtual brick: an NXT with the LEGO firmware 1.29, answering LCP telegrams, no I/O.

:meth:`VirtualBrick.handle` takes one telegram (no framing) and returns the reply telegram, or
None where a real brick sends nothing: no-reply commands (type 0x80/0x81), garbage type bytes,
and everything while the brick is asleep. Unknown opcodes are answered ``02 <opcode> BE``.

Time is the brick's 1 ms tick, advanced explicitly by :meth:`VirtualBrick.advance_ms` (tests: a
manual clock) or by :class:`hardware.sim.vbrick_server.RealTimeClock` (a background thread); the
plant (:class:`~hardware.sim.plant.NxtPlant`, on port A by default) integrates with the power of
its port held in between. The sleep timer counts brick time since the last KEEPALIVE (or wake-up);
at ``sleep_limit_ms`` the brick switches itself off. Starting or stopping a program resets the
motors: every port idle, all counters 0, the plant at rest. The runner program
(``protocol.RUNNER_FILENAME``) is emulated (:mod:`hardware.sim.vbrick_runner`); any other
program runs and does nothing, which is enough to open the mailboxes. Mailboxes:
:mod:`hardware.sim.vbrick_mailbox`; files: :mod:`hardware.sim.vbrick_fs`. Every public method
is thread-safe (one lock).
"""

from __future__ import annotations

import struct
import threading
from collections.abc import Callable
from typing import Final

from hardware.nxt import errors
from hardware.nxt.lcp import FILENAME_FIELD_BYTES, REPLY_SIZES, CommandType, Opcode, Port
from hardware.nxt.runner.protocol import RUNNER_FILENAME
from hardware.sim.plant import Fault, NxtPlant
from hardware.sim.vbrick_files import FILE_COMMANDS, FileCommand, name_field, name_of
from hardware.sim.vbrick_fs import DEFAULT_FLASH_BYTES, OK, FlashFileSystem
from hardware.sim.vbrick_mailbox import MAX_MESSAGE_BYTES, Mailboxes
from hardware.sim.vbrick_outputs import OutputPort, fresh_port
from hardware.sim.vbrick_runner import RunnerEmulation

SLEEP_LIMIT_MS: Final = 600_000
"""The sleep limit KEEPALIVE reports [ms]: 10 minutes, the firmware default."""
FIRMWARE_VERSION: Final = bytes((124, 1, 29, 1))
"""Protocol 1.124, firmware 1.29, each as minor then major."""
DEFAULT_BT_ADDRESS: Final = bytes.fromhex("0016530a0b0c")
N_PORTS: Final = 3
_NO_PROGRAM = errors.NoActiveProgramError.code
_OUT_OF_RANGE = errors.DataOutOfRangeError.code
_INSANE = errors.InsanePacketError.code
_UNKNOWN = errors.UnknownOpcodeError.code
_U8, _U16, _U32 = struct.Struct("<B"), struct.Struct("<H"), struct.Struct("<I")
_SET_OUTPUT = struct.Struct("<BbBBbBI")
Handler = Callable[["VirtualBrick", bytes], tuple[int, bytes]]


class VirtualBrick:
    """A simulated NXT brick around ``plant``; see the module docstring for the semantics."""

    def __init__(
        self,
        plant: NxtPlant | None = None,
        *,
        name: str = "NXT",
        bt_address: bytes = DEFAULT_BT_ADDRESS,
        flash_bytes: int = DEFAULT_FLASH_BYTES,
        sleep_limit_ms: int = SLEEP_LIMIT_MS,
        motor_port: int = Port.A,
    ) -> None:
        """A brick, awake, no program, with ``plant`` (default: the nominal motor) on
        ``motor_port`` (0–2); ``name`` ≤ 15 characters, a 6-byte ``bt_address``, ``flash_bytes``
        of free flash and ``sleep_limit_ms`` [ms] of inactivity before it switches off."""
        self.plant = plant or NxtPlant()
        self.name, self.bt_address = name, bt_address
        self.sleep_limit_ms, self.motor_port = sleep_limit_ms, motor_port
        self.fs = FlashFileSystem(flash_bytes)
        self.mailboxes = Mailboxes()
        self._lock = threading.RLock()
        self._now_ms = self._keepalive_ms = 0
        self._program: str | None = None
        self._runner: RunnerEmulation | None = None
        self.asleep = False
        self.tones: list[tuple[int, int]] = []
        """Every PLAYTONE received: (frequency [Hz], duration [ms]), what a brick would play."""
        self._ports = [fresh_port(0) for _ in range(N_PORTS)]
        self._reset_motors()

    # ------------------------------------------------------------------ public controls

    @property
    def now_ms(self) -> int:
        """Brick time [ms] since it was created."""
        return self._now_ms

    @property
    def program(self) -> str | None:
        """The running program's file name, or None."""
        return self._program

    def handle(self, telegram: bytes) -> bytes | None:
        """The reply to ``telegram`` (no framing), or None where the brick sends none."""
        with self._lock:
            if self.asleep or len(telegram) < 2 or telegram[0] & 0x7F > CommandType.SYSTEM:
                return None
            kind, opcode = telegram[0], telegram[1]
            handler = _HANDLERS.get(opcode)
            if handler is None or (opcode >= 0x80) != bool(kind & CommandType.SYSTEM):
                status, values = _UNKNOWN, b""
            else:
                try:
                    status, values = handler(self, telegram[2:])
                except struct.error:
                    status, values = _INSANE, b""
            if kind & 0x80:
                return None
            return self._reply(opcode, status, values)

    def advance_ms(self, n_ms: int) -> None:
        """Let ``n_ms`` [ms, ≥ 0] of brick time pass: plant, runner, tacho limits, sleep timer."""
        if n_ms < 0:
            raise ValueError("n_ms must be >= 0")
        with self._lock:
            target = self._now_ms + n_ms
            while self._now_ms < target:
                until = min(target, max(self._next_event_ms(), self._now_ms + 1))
                self.plant.advance(self._port_drive(), until - self._now_ms)
                self._now_ms = until
                self._on_time()

    def set_fault(self, fault: Fault) -> None:
        """Inject ``Fault.UNPLUGGED`` or ``Fault.STALL`` into the motor, or ``Fault.NONE``."""
        with self._lock:
            self.plant.set_fault(fault)

    def set_battery_v(self, open_circuit_v: float) -> None:
        """Swap the battery for one of ``open_circuit_v`` [V] (below 6.5 V is low)."""
        with self._lock:
            self.plant.set_battery(open_circuit_v)

    def fall_asleep(self) -> None:
        """Switch off now, as at the sleep limit: the program ends, nothing answers any more."""
        with self._lock:
            self._stop_program()
            self.asleep = True
            self.fs.close_all()

    def wake(self) -> None:
        """Switch on again (files kept, no program, empty mailboxes, sleep timer restarted)."""
        with self._lock:
            self.asleep = False
            self._keepalive_ms = self._now_ms

    # ------------------------------------------------------------------ the runner's view

    def rotation_count(self, port: int) -> int:
        """MotorRotationCount of ``port`` [deg]."""
        return self._ports[port].counts(self._encoder(port))[2]

    def drive(self, port: int, power_pct: int) -> None:
        """What NXC's OnFwdEx/Off do: MOTORON|BRAKE, regulation idle, RUNNING, no limit."""
        self._ports[port] = OutputPort(
            power_pct, 0x03, 0, 0, 0x20, 0, *self._zeros(self._ports[port])
        )

    def rezero_at_rest(self, port: int) -> None:
        """Reset a motor that is at rest and unpowered to exactly 0°, counts kept.

        This aligns the plant's internal 1 ms and 10 ms (battery sag) grids with the run start,
        as :func:`hardware.sim.loop.simulate` does by resetting the plant; a moving motor is
        left alone.
        """
        if port != self.motor_port or not self.plant.stuck or self._port_drive():
            return
        before = self._encoder(port)
        self.plant.reset()
        self._ports[port].rezero(before, self._encoder(port))

    def end_program(self) -> None:
        """The running program ends by itself (motors reset, mailboxes emptied)."""
        self._stop_program()

    # ------------------------------------------------------------------ internals

    def _reply(self, opcode: int, status: int, values: bytes) -> bytes:
        size = REPLY_SIZES.get(Opcode(opcode)) if opcode in _HANDLERS else None
        if size is not None and status not in (OK, _UNKNOWN, _INSANE):
            values = values.ljust(size - 3, b"\0")[: size - 3]
        return bytes((CommandType.REPLY, opcode, status)) + values

    def _encoder(self, port: int) -> int:
        return self.plant.angle_deg if port == self.motor_port else 0

    def _port_drive(self) -> int:
        return self._ports[self.motor_port].drive_pct

    @staticmethod
    def _zeros(port: OutputPort) -> tuple[int, int, int]:
        return port.tacho_zero, port.block_zero, port.rotation_zero

    def _next_event_ms(self) -> int:
        due = [] if self.asleep else [self._keepalive_ms + self.sleep_limit_ms]
        if self._runner is not None:
            due.append(self._runner.next_due_ms())
        if any(p.tacho_limit_deg and p.drive_pct for p in self._ports):
            due.append(self._now_ms + 1)
        return min(due, default=self._now_ms + self.sleep_limit_ms)

    def _on_time(self) -> None:
        for index, port in enumerate(self._ports):
            if port.drive_pct and port.limit_reached(self._encoder(index)):
                port.power_pct, port.run_state = 0, 0x00
        if self._runner is not None:
            self._runner.on_time(self._now_ms)
        if self._now_ms - self._keepalive_ms >= self.sleep_limit_ms and not self.asleep:
            self.fall_asleep()

    def _reset_motors(self) -> None:
        self.plant.reset()
        self._ports = [fresh_port(self._encoder(i)) for i in range(N_PORTS)]

    def _start_program(self, name: str) -> None:
        self._stop_program()
        self._program = name
        self._reset_motors()
        if name == RUNNER_FILENAME:
            self._runner = RunnerEmulation(self, self._now_ms)

    def _stop_program(self) -> None:
        if self._program is None:
            return
        runner, self._runner, self._program = self._runner, None, None
        if runner is not None:
            runner.abandon()
        self.mailboxes.clear()
        self._reset_motors()

    # ------------------------------------------------------------------ direct commands

    def _cmd_start_program(self, body: bytes) -> tuple[int, bytes]:
        name = name_of(body[:FILENAME_FIELD_BYTES])
        if len(body) < FILENAME_FIELD_BYTES:
            return _INSANE, b""
        if self.fs.content(name) is None:
            return errors.BrickFileNotFoundError.code, b""
        if self.fs.busy(name):
            return errors.FileBusyError.code, b""
        self._start_program(name)
        return OK, b""

    def _cmd_stop_program(self, body: bytes) -> tuple[int, bytes]:
        if self._program is None:
            return _NO_PROGRAM, b""
        self._stop_program()
        return OK, b""

    def _cmd_play_tone(self, body: bytes) -> tuple[int, bytes]:
        freq_hz, duration_ms = struct.unpack_from("<HH", body)
        self.tones.append((freq_hz, duration_ms))
        return OK, b""

    def _cmd_set_output_state(self, body: bytes) -> tuple[int, bytes]:
        port, power, mode, regulation, turn, run_state, limit = _SET_OUTPUT.unpack_from(body)
        targets = range(N_PORTS) if port == Port.ALL else [port]
        if port != Port.ALL and port >= N_PORTS:
            return _OUT_OF_RANGE, b""
        for index in targets:
            old = self._ports[index]
            settings = (max(-100, min(100, power)), mode, regulation, turn, run_state, limit)
            self._ports[index] = OutputPort(*settings, *self._zeros(old))
            if limit:  # a new tacho limit counts from here
                self._ports[index].tacho_zero = self._encoder(index)
        return OK, b""

    def _cmd_get_output_state(self, body: bytes) -> tuple[int, bytes]:
        (port,) = _U8.unpack_from(body)
        if port >= N_PORTS:
            return _OUT_OF_RANGE, bytes((port,))
        return OK, self._ports[port].pack(port, self._encoder(port))

    def _cmd_message_write(self, body: bytes) -> tuple[int, bytes]:
        inbox, size = struct.unpack_from("<BB", body)
        data = body[2:]
        if self._program is None:
            return _NO_PROGRAM, b""
        if inbox >= 10:
            return errors.IllegalMailboxError.code, b""
        if not 1 <= size <= MAX_MESSAGE_BYTES or len(data) != size:
            return errors.IllegalSizeError.code, b""
        self.mailboxes.put(inbox, data)
        if self._runner is not None:
            self._runner.on_message(self._now_ms)
        return OK, b""

    def _cmd_reset_motor_position(self, body: bytes) -> tuple[int, bytes]:
        port, relative = struct.unpack_from("<BB", body)
        if port >= N_PORTS:
            return _OUT_OF_RANGE, b""
        if relative:
            self._ports[port].block_zero = self._encoder(port)
        else:
            self._ports[port].rotation_zero = self._encoder(port)
        return OK, b""

    def _cmd_get_battery_level(self, body: bytes) -> tuple[int, bytes]:
        return OK, _U16.pack(max(0, min(0xFFFF, round(self.plant.battery_v * 1000))))

    def _cmd_keep_alive(self, body: bytes) -> tuple[int, bytes]:
        self._keepalive_ms = self._now_ms
        return OK, _U32.pack(self.sleep_limit_ms)

    def _cmd_get_current_program_name(self, body: bytes) -> tuple[int, bytes]:
        if self._program is None:
            return _NO_PROGRAM, b""
        return OK, name_field(self._program)

    def _cmd_message_read(self, body: bytes) -> tuple[int, bytes]:
        remote, local, remove = struct.unpack_from("<BBB", body)
        if self._program is None:
            return _NO_PROGRAM, bytes((local,))
        if remote >= 20 or local >= 10:
            return errors.IllegalMailboxError.code, bytes((local,))
        message = self.mailboxes.take(remote, remove=bool(remove))
        if message is None:
            return errors.MailboxEmptyError.code, bytes((local,))
        return OK, bytes((local, len(message))) + message.ljust(MAX_MESSAGE_BYTES, b"\0")

    # ------------------------------------------------------------------ system commands

    def _cmd_get_firmware_version(self, body: bytes) -> tuple[int, bytes]:
        return OK, FIRMWARE_VERSION

    def _cmd_get_device_info(self, body: bytes) -> tuple[int, bytes]:
        name = self.name.encode("ascii", "replace")[:14].ljust(15, b"\0")
        address = self.bt_address[:6].ljust(7, b"\0")
        return OK, name + address + _U32.pack(0) + _U32.pack(max(0, self.fs.free_bytes))


_HANDLERS: Final[dict[int, Handler]] = {
    Opcode.STARTPROGRAM: VirtualBrick._cmd_start_program,
    Opcode.STOPPROGRAM: VirtualBrick._cmd_stop_program,
    Opcode.PLAYTONE: VirtualBrick._cmd_play_tone,
    Opcode.SETOUTPUTSTATE: VirtualBrick._cmd_set_output_state,
    Opcode.GETOUTPUTSTATE: VirtualBrick._cmd_get_output_state,
    Opcode.MESSAGEWRITE: VirtualBrick._cmd_message_write,
    Opcode.RESETMOTORPOSITION: VirtualBrick._cmd_reset_motor_position,
    Opcode.GETBATTERYLEVEL: VirtualBrick._cmd_get_battery_level,
    Opcode.KEEPALIVE: VirtualBrick._cmd_keep_alive,
    Opcode.GETCURRENTPROGRAMNAME: VirtualBrick._cmd_get_current_program_name,
    Opcode.MESSAGEREAD: VirtualBrick._cmd_message_read,
    Opcode.GETFIRMWAREVERSION: VirtualBrick._cmd_get_firmware_version,
    Opcode.GETDEVICEINFO: VirtualBrick._cmd_get_device_info,
}


def _on_files(command: FileCommand) -> Handler:
    def handler(brick: VirtualBrick, body: bytes) -> tuple[int, bytes]:
        return command(brick.fs, body)

    return handler


_HANDLERS.update({opcode: _on_files(command) for opcode, command in FILE_COMMANDS.items()})
