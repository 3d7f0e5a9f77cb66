"""The virtual brick's system commands on files: LCP bodies in, ``(status, values)`` out.

Each function takes the request body (after ``type opcode``) and the brick's
:class:`~hardware.sim.vbrick_fs.FlashFileSystem`, and returns the status and the reply values
(the brick pads the values of a failed reply to the command's reply size). A body too short for
its fields raises ``struct.error``, which the brick answers with 0xBF (insane packet).
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Final

from hardware.nxt import errors
from hardware.nxt.lcp import FILENAME_FIELD_BYTES, Opcode
from hardware.sim.vbrick_fs import FlashFileSystem

FileCommand = Callable[[FlashFileSystem, bytes], tuple[int, bytes]]
INSANE: Final = errors.InsanePacketError.code
_U8, _U32 = struct.Struct("<B"), struct.Struct("<I")
_HANDLE_U16 = struct.Struct("<BH")
_NAME_SIZE = struct.Struct(f"<{FILENAME_FIELD_BYTES}sI")


def name_of(field: bytes) -> str:
    """The file name in a 20-byte ASCIIZ field (up to its first NUL)."""
    return field[:FILENAME_FIELD_BYTES].split(b"\0", 1)[0].decode("latin-1")


def name_field(name: str) -> bytes:
    """``name`` as a zero-padded 20-byte field."""
    return name.encode("latin-1")[:FILENAME_FIELD_BYTES].ljust(FILENAME_FIELD_BYTES, b"\0")


def has_name(body: bytes) -> bool:
    """True when ``body`` is long enough to hold a file name field."""
    return len(body) >= FILENAME_FIELD_BYTES


def open_read(fs: FlashFileSystem, body: bytes) -> tuple[int, bytes]:
    """OPENREAD filename[20] → handle u8, size u32."""
    if not has_name(body):
        return INSANE, b""
    status, handle, size = fs.open_read(name_of(body))
    return status, struct.pack("<BI", handle, size)


def open_write(fs: FlashFileSystem, body: bytes) -> tuple[int, bytes]:
    """OPENWRITE filename[20] size u32 → handle u8."""
    field, size = _NAME_SIZE.unpack_from(body)
    status, handle = fs.open_write(name_of(field), size)
    return status, bytes((handle,))


def read(fs: FlashFileSystem, body: bytes) -> tuple[int, bytes]:
    """READ handle u8, n u16 → handle u8, n u16, data[n]."""
    handle, n_bytes = _HANDLE_U16.unpack_from(body)
    status, data = fs.read(handle, n_bytes)
    return status, _HANDLE_U16.pack(handle, len(data)) + data


def write(fs: FlashFileSystem, body: bytes) -> tuple[int, bytes]:
    """WRITE handle u8, data[n] → handle u8, written u16."""
    if len(body) < 2:
        return INSANE, b""
    status, written = fs.write(body[0], body[1:])
    return status, _HANDLE_U16.pack(body[0], written)


def close(fs: FlashFileSystem, body: bytes) -> tuple[int, bytes]:
    """CLOSE handle u8 → handle u8."""
    (handle,) = _U8.unpack_from(body)
    return fs.close(handle), bytes((handle,))


def delete(fs: FlashFileSystem, body: bytes) -> tuple[int, bytes]:
    """DELETE filename[20] → filename[20]."""
    if not has_name(body):
        return INSANE, b""
    name = name_of(body)
    return fs.delete(name), name_field(name)


def find_first(fs: FlashFileSystem, body: bytes) -> tuple[int, bytes]:
    """FINDFIRST pattern[20] → handle u8, filename[20], size u32."""
    if not has_name(body):
        return INSANE, b""
    return _found(*fs.find_first(name_of(body)))


def find_next(fs: FlashFileSystem, body: bytes) -> tuple[int, bytes]:
    """FINDNEXT handle u8 → handle u8, filename[20], size u32."""
    (handle,) = _U8.unpack_from(body)
    return _found(*fs.find_next(handle))


def _found(status: int, handle: int, name: str, size: int) -> tuple[int, bytes]:
    return status, bytes((handle,)) + name_field(name) + _U32.pack(size)


FILE_COMMANDS: Final[Mapping[int, FileCommand]] = MappingProxyType({
    Opcode.OPENREAD: open_read, Opcode.OPENWRITE: open_write, Opcode.READ: read,
    Opcode.WRITE: write, Opcode.CLOSE: close, Opcode.DELETE: delete,
    Opcode.FINDFIRST: find_first, Opcode.FINDNEXT: find_next,
})  # fmt: skip
"""System opcode → its file command."""
