"""Errors of the NXT driver: one root, protocol and link failures, and one class per LCP status.

``NxtError`` is the root of everything the codec, the :class:`~hardware.nxt.brick.Brick` and the
transports raise. The status classes below mirror the LCP status byte (reply byte 2) one to one;
:data:`hardware.nxt.lcp.STATUS_ERRORS` maps each code to its class, and a fresh instance is raised
for every failed reply.
"""

from __future__ import annotations

from typing import ClassVar


class NxtError(Exception):
    """Root of every error raised by the NXT codec, driver and transports."""


class ParameterError(NxtError, ValueError):
    """A command parameter out of its documented range; raised before anything is sent."""


class TransportError(NxtError):
    """The link to the brick failed: not found, no permission, closed or an I/O error."""


class ReplyTimeoutError(TransportError, TimeoutError):
    """No complete telegram arrived within the timeout; the link may be merely slow."""


class ProtocolError(NxtError):
    """A malformed reply: truncated, impossible length, wrong or unknown opcode, bad fields."""


class LcpStatusError(NxtError):
    """The brick answered with a non-zero status byte.

    ``opcode`` is the command's opcode and ``status`` the status byte (0x01–0xFF). Subclasses
    fix ``code`` and ``description``; this base class is raised as is for an undocumented code.
    """

    code: ClassVar[int] = -1
    description: ClassVar[str] = "undocumented status"

    def __init__(self, opcode: int, status: int | None = None) -> None:
        self.opcode = opcode
        self.status = self.code if status is None else status
        super().__init__(
            f"opcode 0x{opcode:02X} failed with status 0x{self.status:02X}: {self.description}"
        )


class PendingTransactionError(LcpStatusError):
    """0x20: a communication transaction is still pending."""

    code, description = 0x20, "pending communication transaction"


class MailboxEmptyError(LcpStatusError):
    """0x40: the mailbox queue is empty."""

    code, description = 0x40, "mailbox queue empty"


class NoMoreHandlesError(LcpStatusError):
    """0x81: no file handle is free."""

    code, description = 0x81, "no more handles"


class NoSpaceError(LcpStatusError):
    """0x82: no space left in flash."""

    code, description = 0x82, "no space"


class NoMoreFilesError(LcpStatusError):
    """0x83: no more files (the file table is full, or a search is exhausted)."""

    code, description = 0x83, "no more files"


class EndOfFileExpectedError(LcpStatusError):
    """0x84: end of file expected."""

    code, description = 0x84, "end of file expected"


class EndOfFileError(LcpStatusError):
    """0x85: end of file reached."""

    code, description = 0x85, "end of file"


class NotLinearFileError(LcpStatusError):
    """0x86: not a linear file."""

    code, description = 0x86, "not a linear file"


class BrickFileNotFoundError(LcpStatusError):
    """0x87: file not found on the brick."""

    code, description = 0x87, "file not found"


class HandleAlreadyClosedError(LcpStatusError):
    """0x88: the handle is already closed."""

    code, description = 0x88, "handle already closed"


class NoLinearSpaceError(LcpStatusError):
    """0x89: no contiguous space for a linear file."""

    code, description = 0x89, "no linear space"


class UndefinedBrickError(LcpStatusError):
    """0x8A: undefined error."""

    code, description = 0x8A, "undefined error"


class FileBusyError(LcpStatusError):
    """0x8B: the file is busy."""

    code, description = 0x8B, "file is busy"


class NoWriteBuffersError(LcpStatusError):
    """0x8C: no write buffers."""

    code, description = 0x8C, "no write buffers"


class AppendNotPossibleError(LcpStatusError):
    """0x8D: append not possible."""

    code, description = 0x8D, "append not possible"


class FileFullError(LcpStatusError):
    """0x8E: the file is full."""

    code, description = 0x8E, "file is full"


class BrickFileExistsError(LcpStatusError):
    """0x8F: the file already exists on the brick."""

    code, description = 0x8F, "file exists"


class ModuleNotFoundOnBrickError(LcpStatusError):
    """0x90: firmware module not found."""

    code, description = 0x90, "module not found"


class OutOfBoundsError(LcpStatusError):
    """0x91: out of bounds."""

    code, description = 0x91, "out of bounds"


class IllegalFileNameError(LcpStatusError):
    """0x92: illegal file name."""

    code, description = 0x92, "illegal file name"


class IllegalHandleError(LcpStatusError):
    """0x93: illegal handle."""

    code, description = 0x93, "illegal handle"


class RequestFailedError(LcpStatusError):
    """0xBD: request failed (for example, the named file was not found)."""

    code, description = 0xBD, "request failed"


class UnknownOpcodeError(LcpStatusError):
    """0xBE: the brick does not know the command opcode."""

    code, description = 0xBE, "unknown command opcode"


class InsanePacketError(LcpStatusError):
    """0xBF: insane packet."""

    code, description = 0xBF, "insane packet"


class DataOutOfRangeError(LcpStatusError):
    """0xC0: data contains out-of-range values."""

    code, description = 0xC0, "data out of range"


class CommunicationBusError(LcpStatusError):
    """0xDD: communication bus error."""

    code, description = 0xDD, "communication bus error"


class CommunicationBufferFullError(LcpStatusError):
    """0xDE: no free memory in the communication buffer."""

    code, description = 0xDE, "no free memory in communication buffer"


class ChannelNotValidError(LcpStatusError):
    """0xDF: the specified channel or connection is not valid."""

    code, description = 0xDF, "channel not valid"


class ChannelBusyError(LcpStatusError):
    """0xE0: the specified channel or connection is not configured or busy."""

    code, description = 0xE0, "channel not configured or busy"


class NoActiveProgramError(LcpStatusError):
    """0xEC: no program is running."""

    code, description = 0xEC, "no active program"


class IllegalSizeError(LcpStatusError):
    """0xED: illegal size."""

    code, description = 0xED, "illegal size"


class IllegalMailboxError(LcpStatusError):
    """0xEE: illegal mailbox queue id."""

    code, description = 0xEE, "illegal mailbox queue"


class InvalidFieldError(LcpStatusError):
    """0xEF: attempt to access an invalid field of a structure."""

    code, description = 0xEF, "invalid field"


class BadInputOutputError(LcpStatusError):
    """0xF0: bad input or output specified."""

    code, description = 0xF0, "bad input or output"


class InsufficientMemoryError(LcpStatusError):
    """0xFB: insufficient memory available."""

    code, description = 0xFB, "insufficient memory"


class BadArgumentsError(LcpStatusError):
    """0xFF: bad arguments."""

    code, description = 0xFF, "bad arguments"
