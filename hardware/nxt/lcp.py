"""The LEGO Communication Protocol (LCP): opcodes, constants, the status table and shared checks.

A telegram is ``type opcode parameters…`` with little-endian integers; a reply is
``02 opcode status values…``. The telegram builders are in :mod:`hardware.nxt.telegrams`, the
reply parsers in :mod:`hardware.nxt.replies`.
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import IntEnum, IntFlag
from types import MappingProxyType
from typing import Final

from hardware.nxt import errors
from hardware.nxt.errors import LcpStatusError, ParameterError, ProtocolError


class CommandType(IntEnum):
    """Byte 0 of a telegram."""

    DIRECT = 0x00
    """Direct command, reply required."""
    SYSTEM = 0x01
    """System command, reply required."""
    REPLY = 0x02
    """A reply from the brick."""
    DIRECT_NO_REPLY = 0x80
    """Direct command, no reply."""
    SYSTEM_NO_REPLY = 0x81
    """System command, no reply."""


NO_REPLY_BIT: Final = 0x80


class Opcode(IntEnum):
    """Byte 1 of a telegram: the command. Values below 0x80 are direct commands."""

    STARTPROGRAM = 0x00
    """Start a program file (``.rxe``)."""
    STOPPROGRAM = 0x01
    """Stop the running program."""
    PLAYTONE = 0x03
    """Play a tone: frequency [Hz], duration [ms]."""
    SETOUTPUTSTATE = 0x04
    """Set a motor port's power, mode, regulation and run state."""
    GETOUTPUTSTATE = 0x06
    """Read a motor port's state and counters."""
    MESSAGEWRITE = 0x09
    """Put a message into one of the brick's inboxes (0–9)."""
    RESETMOTORPOSITION = 0x0A
    """Reset a motor's block tacho or rotation counter."""
    GETBATTERYLEVEL = 0x0B
    """Battery voltage [mV]."""
    KEEPALIVE = 0x0D
    """Reset the sleep timer; returns the sleep limit [ms]."""
    GETCURRENTPROGRAMNAME = 0x11
    """Name of the running program."""
    MESSAGEREAD = 0x13
    """Take a message from one of the brick's queues (0–19)."""
    OPENREAD = 0x80
    """Open a file for reading."""
    OPENWRITE = 0x81
    """Create a file and open it for writing."""
    READ = 0x82
    """Read bytes from an open file."""
    WRITE = 0x83
    """Write bytes to an open file."""
    CLOSE = 0x84
    """Close a file handle."""
    DELETE = 0x85
    """Delete a file."""
    FINDFIRST = 0x86
    """Start a file search with a wildcard pattern."""
    FINDNEXT = 0x87
    """Continue a file search."""
    GETFIRMWAREVERSION = 0x88
    """Protocol and firmware versions."""
    GETDEVICEINFO = 0x9B
    """Brick name, Bluetooth address, free flash."""


class OutputMode(IntFlag):
    """SETOUTPUTSTATE mode bits."""

    IDLE = 0x00
    """Motor off (coast)."""
    MOTORON = 0x01
    """Drive the motor with the set power."""
    BRAKE = 0x02
    """Brake between PWM pulses (electronic braking)."""
    REGULATED = 0x04
    """Enable the firmware's regulation (see :class:`RegulationMode`)."""


class RegulationMode(IntEnum):
    """SETOUTPUTSTATE regulation mode; the firmware regulates only every 100 ms."""

    IDLE = 0
    """No regulation: open loop, the plant for a control lab."""
    MOTOR_SPEED = 1
    """Firmware speed regulation."""
    MOTOR_SYNC = 2
    """Firmware synchronisation of two motors."""


class RunState(IntEnum):
    """SETOUTPUTSTATE run state."""

    IDLE = 0x00
    """Output idle."""
    RAMPUP = 0x10
    """Ramp the power up to the set value over the tacho limit."""
    RUNNING = 0x20
    """Run at the set power."""
    RAMPDOWN = 0x40
    """Ramp the power down over the tacho limit."""


class Port(IntEnum):
    """Motor output ports."""

    A = 0
    """Output A."""
    B = 1
    """Output B."""
    C = 2
    """Output C."""
    ALL = 0xFF
    """All three outputs (SETOUTPUTSTATE only)."""


MAX_MESSAGE_CHARS: Final = 58
MAILBOX_COUNT: Final = 10
FILENAME_FIELD_BYTES: Final = 20
READ_OVERHEAD: Final = 6
WRITE_OVERHEAD: Final = 3

_STATUS_CLASSES: Final[tuple[type[LcpStatusError], ...]] = (
    errors.PendingTransactionError, errors.MailboxEmptyError, errors.NoMoreHandlesError,
    errors.NoSpaceError, errors.NoMoreFilesError, errors.EndOfFileExpectedError,
    errors.EndOfFileError, errors.NotLinearFileError, errors.BrickFileNotFoundError,
    errors.HandleAlreadyClosedError, errors.NoLinearSpaceError, errors.UndefinedBrickError,
    errors.FileBusyError, errors.NoWriteBuffersError, errors.AppendNotPossibleError,
    errors.FileFullError, errors.BrickFileExistsError, errors.ModuleNotFoundOnBrickError,
    errors.OutOfBoundsError, errors.IllegalFileNameError, errors.IllegalHandleError,
    errors.RequestFailedError, errors.UnknownOpcodeError, errors.InsanePacketError,
    errors.DataOutOfRangeError, errors.CommunicationBusError,
    errors.CommunicationBufferFullError, errors.ChannelNotValidError, errors.ChannelBusyError,
    errors.NoActiveProgramError, errors.IllegalSizeError, errors.IllegalMailboxError,
    errors.InvalidFieldError, errors.BadInputOutputError, errors.InsufficientMemoryError,
    errors.BadArgumentsError,
)  # fmt: skip
STATUS_ERRORS: Final[Mapping[int, type[LcpStatusError]]] = MappingProxyType(
    {cls.code: cls for cls in _STATUS_CLASSES}
)
"""Status byte → exception class, for every non-zero code of the LCP."""

REPLY_SIZES: Final[Mapping[Opcode, int | None]] = MappingProxyType({
    Opcode.STARTPROGRAM: 3, Opcode.STOPPROGRAM: 3, Opcode.PLAYTONE: 3, Opcode.SETOUTPUTSTATE: 3,
    Opcode.GETOUTPUTSTATE: 25, Opcode.MESSAGEWRITE: 3, Opcode.RESETMOTORPOSITION: 3,
    Opcode.GETBATTERYLEVEL: 5, Opcode.KEEPALIVE: 7, Opcode.GETCURRENTPROGRAMNAME: 23,
    Opcode.MESSAGEREAD: 64, Opcode.OPENREAD: 8, Opcode.OPENWRITE: 4, Opcode.READ: None,
    Opcode.WRITE: 6, Opcode.CLOSE: 4, Opcode.DELETE: 23, Opcode.FINDFIRST: 28,
    Opcode.FINDNEXT: 28, Opcode.GETFIRMWAREVERSION: 7, Opcode.GETDEVICEINFO: 33,
})  # fmt: skip
"""Exact length [bytes] of a successful reply telegram; None where it varies (READ)."""


def check_range(name: str, value: int, low: int, high: int) -> int:
    """Return ``value`` if ``low ≤ value ≤ high``; raises ParameterError otherwise."""
    if not low <= value <= high:
        raise ParameterError(f"{name} must be in {low}..{high}, got {value}")
    return value


def check_handle(sent: int, got: int) -> None:
    """ProtocolError unless a reply's handle ``got`` is the request's handle ``sent``."""
    if sent != got:
        raise ProtocolError(f"reply for handle {got}, expected {sent}")


def is_valid_filename(name: str, *, pattern: bool = False) -> bool:
    """True for a brick file name: 1–15 printable ASCII characters, a dot and a 1–3 character
    extension; ``*`` wildcards only when ``pattern`` (FINDFIRST)."""
    base, dot, ext = name.partition(".")
    return (
        name.isascii()
        and name.isprintable()
        and dot == "."
        and 1 <= len(base) <= 15
        and 1 <= len(ext) <= 3
        and "." not in ext
        and (pattern or "*" not in name)
    )


def filename_field(name: str, *, pattern: bool = False) -> bytes:
    """``name`` as the 20-byte ASCIIZ 15.3 field, zero padded; ParameterError unless
    :func:`is_valid_filename`."""
    if not is_valid_filename(name, pattern=pattern):
        raise ParameterError(f"file name must be ASCII 15.3 (like 'genctl.rxe'), got {name!r}")
    return name.encode("ascii").ljust(FILENAME_FIELD_BYTES, b"\0")
