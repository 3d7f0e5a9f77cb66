"""LCP reply parsers and the typed values they return.

Parsers take a whole reply telegram, check its type, opcode, status and exact length, and return
a typed value; a failed status raises a fresh instance of its class from
:data:`~hardware.nxt.lcp.STATUS_ERRORS`, a malformed reply raises
:class:`~hardware.nxt.errors.ProtocolError`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Final

from hardware.nxt.errors import LcpStatusError, ProtocolError
from hardware.nxt.lcp import (
    REPLY_SIZES,
    STATUS_ERRORS,
    CommandType,
    Opcode,
    OutputMode,
    RegulationMode,
    RunState,
)

_KNOWN_OPCODES: Final = frozenset(int(op) for op in Opcode)
_U16, _U32 = struct.Struct("<H"), struct.Struct("<I")
_HANDLE_U16 = struct.Struct("<BH")
_OUTPUT_STATE = struct.Struct("<BbBBbBIiii")
_MESSAGE = struct.Struct("<BB59s")
_OPENED = struct.Struct("<BI")
_FOUND = struct.Struct("<B20sI")
_FIRMWARE = struct.Struct("<BBBB")
_DEVICE_INFO = struct.Struct("<15s7sII")


@dataclass(frozen=True, slots=True)
class OutputState:
    """A motor port's state (GETOUTPUTSTATE). Counters in degrees at the output shaft."""

    port: int
    power_pct: int
    mode: OutputMode
    regulation: RegulationMode
    turn_ratio: int
    run_state: RunState
    tacho_limit_deg: int
    tacho_count_deg: int
    block_tacho_count_deg: int
    rotation_count_deg: int


@dataclass(frozen=True, slots=True)
class FirmwareVersion:
    """Protocol and firmware versions (GETFIRMWAREVERSION)."""

    protocol_major: int
    protocol_minor: int
    firmware_major: int
    firmware_minor: int

    @property
    def protocol(self) -> str:
        """The protocol version as ``major.minor``, e.g. ``1.124``."""
        return f"{self.protocol_major}.{self.protocol_minor}"

    @property
    def firmware(self) -> str:
        """The firmware version as ``major.minor``, e.g. ``1.29``."""
        return f"{self.firmware_major}.{self.firmware_minor}"


@dataclass(frozen=True, slots=True)
class BrickInfo:
    """GETDEVICEINFO: name, Bluetooth address ``00:16:53:…``, signal strength, free flash [B]."""

    name: str
    bt_address: str
    signal_strength: int
    free_flash_bytes: int


@dataclass(frozen=True, slots=True)
class MailboxMessage:
    """A message taken from a queue (MESSAGEREAD), without its trailing NUL."""

    local_inbox: int
    text: str


@dataclass(frozen=True, slots=True)
class OpenedFile:
    """A file opened for reading (OPENREAD): its handle and size [bytes]."""

    handle: int
    size_bytes: int


@dataclass(frozen=True, slots=True)
class FileEntry:
    """A file found by FINDFIRST/FINDNEXT: the search handle, the name and its size [bytes]."""

    handle: int
    name: str
    size_bytes: int


def check_status(opcode: int, status: int) -> None:
    """Raise a fresh instance of the class for a non-zero ``status`` (LcpStatusError subclass)."""
    if status:
        raise STATUS_ERRORS.get(status, LcpStatusError)(opcode, status)


def reply_values(reply: bytes, opcode: Opcode) -> bytes:
    """The values after ``02 opcode status`` of a successful reply to ``opcode``.

    Raises ProtocolError for a truncated reply, a type byte other than 0x02, an unknown or
    unexpected opcode, or a length other than :data:`REPLY_SIZES`; raises the status's
    LcpStatusError subclass for a failed status.
    """
    if len(reply) < 3:
        raise ProtocolError(f"truncated reply of {len(reply)} bytes: {reply.hex(' ')!r}")
    if reply[0] != CommandType.REPLY:
        raise ProtocolError(f"type byte 0x{reply[0]:02X} is not a reply")
    if reply[1] not in _KNOWN_OPCODES:
        raise ProtocolError(f"reply with unknown opcode 0x{reply[1]:02X}")
    if reply[1] != opcode:
        raise ProtocolError(f"reply to {Opcode(reply[1]).name} while waiting for {opcode.name}")
    check_status(opcode, reply[2])
    size = REPLY_SIZES[opcode]
    if size is not None and len(reply) != size:
        raise ProtocolError(f"{opcode.name} reply of {len(reply)} bytes, expected {size}")
    return reply[3:]


def parse_ack(reply: bytes, opcode: Opcode) -> None:
    """Check a reply that carries no values (STARTPROGRAM, SETOUTPUTSTATE, …)."""
    reply_values(reply, opcode)


def parse_output_state(reply: bytes) -> OutputState:
    """GETOUTPUTSTATE reply → OutputState; ProtocolError on an unknown enum value."""
    fields = _OUTPUT_STATE.unpack(reply_values(reply, Opcode.GETOUTPUTSTATE))
    port, power, mode, regulation, turn, run_state, limit, tacho, block, rotation = fields
    try:
        return OutputState(
            port, power, OutputMode(mode), RegulationMode(regulation), turn,
            RunState(run_state), limit, tacho, block, rotation,
        )  # fmt: skip
    except ValueError as err:
        raise ProtocolError(f"GETOUTPUTSTATE reply: {err}") from err


def parse_battery_level(reply: bytes) -> int:
    """GETBATTERYLEVEL reply → battery voltage [mV]."""
    return int(_U16.unpack(reply_values(reply, Opcode.GETBATTERYLEVEL))[0])


def parse_keep_alive(reply: bytes) -> int:
    """KEEPALIVE reply → sleep limit [ms]."""
    return int(_U32.unpack(reply_values(reply, Opcode.KEEPALIVE))[0])


def parse_current_program_name(reply: bytes) -> str:
    """GETCURRENTPROGRAMNAME reply → the running program's file name."""
    return _asciiz(reply_values(reply, Opcode.GETCURRENTPROGRAMNAME))


def parse_message_read(reply: bytes) -> MailboxMessage:
    """MESSAGEREAD reply → message; MailboxEmptyError on 0x40, ProtocolError if size > 59."""
    local_inbox, size, data = _MESSAGE.unpack(reply_values(reply, Opcode.MESSAGEREAD))
    if size > len(data):
        raise ProtocolError(f"MESSAGEREAD claims {size} bytes of at most {len(data)}")
    return MailboxMessage(local_inbox, _asciiz(data[:size]))


def parse_open_read(reply: bytes) -> OpenedFile:
    """OPENREAD reply → handle and file size [bytes]."""
    return OpenedFile(*_OPENED.unpack(reply_values(reply, Opcode.OPENREAD)))


def parse_open_write(reply: bytes) -> int:
    """OPENWRITE reply → handle."""
    return int(reply_values(reply, Opcode.OPENWRITE)[0])


def parse_read(reply: bytes) -> tuple[int, bytes]:
    """READ reply → (handle, data); ProtocolError when the count disagrees with the data."""
    values = reply_values(reply, Opcode.READ)
    if len(values) < _HANDLE_U16.size:
        raise ProtocolError(f"truncated READ reply of {len(reply)} bytes")
    handle, n_bytes = _HANDLE_U16.unpack_from(values)
    data = values[_HANDLE_U16.size :]
    if len(data) != n_bytes:
        raise ProtocolError(f"READ reply claims {n_bytes} bytes but carries {len(data)}")
    return handle, data


def parse_write(reply: bytes) -> tuple[int, int]:
    """WRITE reply → (handle, bytes written)."""
    handle, written = _HANDLE_U16.unpack(reply_values(reply, Opcode.WRITE))
    return handle, written


def parse_close(reply: bytes) -> int:
    """CLOSE reply → handle."""
    return int(reply_values(reply, Opcode.CLOSE)[0])


def parse_delete(reply: bytes) -> str:
    """DELETE reply → the deleted file's name."""
    return _asciiz(reply_values(reply, Opcode.DELETE))


def parse_find(reply: bytes, opcode: Opcode = Opcode.FINDFIRST) -> FileEntry:
    """FINDFIRST/FINDNEXT reply (``opcode``) → FileEntry; BrickFileNotFoundError at the end."""
    handle, name, size = _FOUND.unpack(reply_values(reply, opcode))
    return FileEntry(handle, _asciiz(name), size)


def parse_firmware_version(reply: bytes) -> FirmwareVersion:
    """GETFIRMWAREVERSION reply → FirmwareVersion."""
    p_minor, p_major, f_minor, f_major = _FIRMWARE.unpack(
        reply_values(reply, Opcode.GETFIRMWAREVERSION)
    )
    return FirmwareVersion(p_major, p_minor, f_major, f_minor)


def parse_device_info(reply: bytes) -> BrickInfo:
    """GETDEVICEINFO reply → BrickInfo (address from the first 6 of its 7 bytes)."""
    name, address, signal, free = _DEVICE_INFO.unpack(reply_values(reply, Opcode.GETDEVICEINFO))
    return BrickInfo(_asciiz(name), ":".join(f"{b:02X}" for b in address[:6]), signal, free)


def _asciiz(raw: bytes) -> str:
    return raw.split(b"\0", 1)[0].decode("latin-1")
