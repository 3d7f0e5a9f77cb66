"""LCP telegram builders: one function per command in :class:`~hardware.nxt.lcp.Opcode`.

Builders return telegrams without any transport framing and refuse out-of-range parameters with
:class:`~hardware.nxt.errors.ParameterError` before anything is sent.

Only the commands listed in :class:`~hardware.nxt.lcp.Opcode` exist here. BOOTCMD (0x97) erases
the firmware and is deliberately absent: nothing in this module can build it.
"""

from __future__ import annotations

import struct
from enum import IntEnum

from hardware.nxt.errors import ParameterError
from hardware.nxt.lcp import (
    MAILBOX_COUNT,
    MAX_MESSAGE_CHARS,
    NO_REPLY_BIT,
    CommandType,
    Opcode,
    OutputMode,
    Port,
    RegulationMode,
    RunState,
    check_range,
    filename_field,
)

_U8, _U32 = struct.Struct("<B"), struct.Struct("<I")
_HANDLE_U16 = struct.Struct("<BH")
_TONE = struct.Struct("<HH")
_SET_OUTPUT = struct.Struct("<BbBBbBI")
_MESSAGE_READ = struct.Struct("<BBB")


def _message_bytes(text: str) -> bytes:
    if not text.isascii() or "\0" in text or len(text) > MAX_MESSAGE_CHARS:
        raise ParameterError(
            f"a message is at most {MAX_MESSAGE_CHARS} ASCII characters without NUL, got {text!r}"
        )
    return text.encode("ascii") + b"\0"


def _telegram(opcode: Opcode, body: bytes = b"", *, reply: bool = True) -> bytes:
    kind = CommandType.SYSTEM if opcode >= NO_REPLY_BIT else CommandType.DIRECT
    return bytes((kind if reply else kind | NO_REPLY_BIT, opcode)) + body


def start_program(name: str, *, reply: bool = True) -> bytes:
    """STARTPROGRAM ``name`` (ASCIIZ 15.3, e.g. ``genctl.rxe``); raises ParameterError."""
    return _telegram(Opcode.STARTPROGRAM, filename_field(name), reply=reply)


def stop_program(*, reply: bool = True) -> bytes:
    """STOPPROGRAM."""
    return _telegram(Opcode.STOPPROGRAM, reply=reply)


def play_tone(freq_hz: int, duration_ms: int, *, reply: bool = True) -> bytes:
    """PLAYTONE: frequency [Hz] and duration [ms], each 0..65535; raises ParameterError."""
    check_range("freq_hz", freq_hz, 0, 0xFFFF)
    check_range("duration_ms", duration_ms, 0, 0xFFFF)
    return _telegram(Opcode.PLAYTONE, _TONE.pack(freq_hz, duration_ms), reply=reply)


def set_output_state(
    port: int,
    power_pct: int,
    mode: int,
    regulation: int,
    turn_ratio: int,
    run_state: int,
    tacho_limit_deg: int,
    *,
    reply: bool = True,
) -> bytes:
    """SETOUTPUTSTATE. Raises ParameterError before sending anything when out of range.

    ``port`` 0–2 or 0xFF (all); ``power_pct`` −100..100; ``mode`` :class:`OutputMode` bits;
    ``regulation`` a :class:`RegulationMode`; ``turn_ratio`` −100..100; ``run_state`` a
    :class:`RunState`; ``tacho_limit_deg`` 0..2³²−1 [deg], 0 runs forever.
    """
    _check_port(port, allow_all=True)
    check_range("power_pct", power_pct, -100, 100)
    check_range("mode", mode, 0, OutputMode.MOTORON | OutputMode.BRAKE | OutputMode.REGULATED)
    _check_member("regulation", regulation, RegulationMode)
    check_range("turn_ratio", turn_ratio, -100, 100)
    _check_member("run_state", run_state, RunState)
    check_range("tacho_limit_deg", tacho_limit_deg, 0, 0xFFFFFFFF)
    body = _SET_OUTPUT.pack(
        port, power_pct, mode, regulation, turn_ratio, run_state, tacho_limit_deg
    )
    return _telegram(Opcode.SETOUTPUTSTATE, body, reply=reply)


def get_output_state(port: int) -> bytes:
    """GETOUTPUTSTATE of ``port`` 0–2; raises ParameterError."""
    return _telegram(Opcode.GETOUTPUTSTATE, _U8.pack(_check_port(port)))


def message_write(inbox: int, text: str, *, reply: bool = True) -> bytes:
    """MESSAGEWRITE ``text`` (≤ 58 ASCII characters) to ``inbox`` 0–9; raises ParameterError."""
    check_range("inbox", inbox, 0, MAILBOX_COUNT - 1)
    data = _message_bytes(text)
    return _telegram(Opcode.MESSAGEWRITE, bytes((inbox, len(data))) + data, reply=reply)


def reset_motor_position(port: int, relative: bool, *, reply: bool = True) -> bytes:
    """RESETMOTORPOSITION of ``port`` 0–2: block tacho if ``relative``, else the rotation count."""
    body = bytes((_check_port(port), int(relative)))
    return _telegram(Opcode.RESETMOTORPOSITION, body, reply=reply)


def get_battery_level() -> bytes:
    """GETBATTERYLEVEL."""
    return _telegram(Opcode.GETBATTERYLEVEL)


def keep_alive(*, reply: bool = True) -> bytes:
    """KEEPALIVE."""
    return _telegram(Opcode.KEEPALIVE, reply=reply)


def get_current_program_name() -> bytes:
    """GETCURRENTPROGRAMNAME."""
    return _telegram(Opcode.GETCURRENTPROGRAMNAME)


def message_read(remote_inbox: int, local_inbox: int, remove: bool) -> bytes:
    """MESSAGEREAD from ``remote_inbox`` 0–19 (10–19: outgoing), ``local_inbox`` 0–9."""
    check_range("remote_inbox", remote_inbox, 0, 2 * MAILBOX_COUNT - 1)
    check_range("local_inbox", local_inbox, 0, MAILBOX_COUNT - 1)
    body = _MESSAGE_READ.pack(remote_inbox, local_inbox, int(remove))
    return _telegram(Opcode.MESSAGEREAD, body)


def open_read(name: str) -> bytes:
    """OPENREAD ``name`` (ASCIIZ 15.3); raises ParameterError."""
    return _telegram(Opcode.OPENREAD, filename_field(name))


def open_write(name: str, size_bytes: int) -> bytes:
    """OPENWRITE ``name`` (ASCIIZ 15.3) of ``size_bytes`` 0..2³²−1; raises ParameterError."""
    check_range("size_bytes", size_bytes, 0, 0xFFFFFFFF)
    return _telegram(Opcode.OPENWRITE, filename_field(name) + _U32.pack(size_bytes))


def read(handle: int, n_bytes: int) -> bytes:
    """READ ``n_bytes`` 1..65535 from ``handle`` 0..255; raises ParameterError."""
    check_range("handle", handle, 0, 0xFF)
    check_range("n_bytes", n_bytes, 1, 0xFFFF)
    return _telegram(Opcode.READ, _HANDLE_U16.pack(handle, n_bytes))


def write(handle: int, data: bytes) -> bytes:
    """WRITE ``data`` (1..65535 bytes; the transport limits it further) to ``handle``."""
    check_range("handle", handle, 0, 0xFF)
    check_range("len(data)", len(data), 1, 0xFFFF)
    return _telegram(Opcode.WRITE, bytes((handle,)) + data)


def close(handle: int) -> bytes:
    """CLOSE ``handle`` 0..255; raises ParameterError."""
    return _telegram(Opcode.CLOSE, _U8.pack(check_range("handle", handle, 0, 0xFF)))


def delete(name: str) -> bytes:
    """DELETE ``name`` (ASCIIZ 15.3); raises ParameterError."""
    return _telegram(Opcode.DELETE, filename_field(name))


def find_first(pattern: str) -> bytes:
    """FINDFIRST ``pattern`` (15.3 with ``*`` wildcards, e.g. ``*.rxe``); raises ParameterError."""
    return _telegram(Opcode.FINDFIRST, filename_field(pattern, pattern=True))


def find_next(handle: int) -> bytes:
    """FINDNEXT with the search ``handle`` 0..255; raises ParameterError."""
    return _telegram(Opcode.FINDNEXT, _U8.pack(check_range("handle", handle, 0, 0xFF)))


def get_firmware_version() -> bytes:
    """GETFIRMWAREVERSION."""
    return _telegram(Opcode.GETFIRMWAREVERSION)


def get_device_info() -> bytes:
    """GETDEVICEINFO."""
    return _telegram(Opcode.GETDEVICEINFO)


def _check_port(port: int, *, allow_all: bool = False) -> int:
    if port == Port.ALL and allow_all:
        return port
    return check_range("port", port, Port.A, Port.C)


def _check_member(name: str, value: int, enum: type[IntEnum]) -> None:
    if value not in {int(member) for member in enum}:
        raise ParameterError(f"{name} must be one of {[int(m) for m in enum]}, got {value}")
