"""The virtual brick's flash file system: the LEGO firmware's loader, as seen over LCP.

Files are linear: OPENWRITE declares the size, WRITE fills it, CLOSE commits it. A file closed
before it is full keeps its declared size (the rest reads as zeros), which is how the runner's
preallocated log file behaves. Handles are shared by open files and searches, 16 of them like the
firmware's handle table. Status codes are those of nxt-hardware.md §4; every method returns a
``(status, …)`` tuple so that the caller can put the status straight into the reply.
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass, field
from typing import Final

from hardware.nxt import errors
from hardware.nxt.lcp import is_valid_filename

DEFAULT_FLASH_BYTES: Final = 122_880
"""Free user flash [bytes] of a freshly formatted brick (the order of a real one's)."""
MAX_HANDLES: Final = 16
MAX_FILES: Final = 63
MAX_NAME_CHARS: Final = 19
OK: Final = 0x00


@dataclass
class _File:
    size: int
    data: bytearray = field(default_factory=bytearray)

    def content(self) -> bytes:
        return bytes(self.data).ljust(self.size, b"\0")


@dataclass
class _Handle:
    kind: str  # "read", "write" or "find"
    name: str = ""
    position: int = 0
    matches: list[str] = field(default_factory=list)


class FlashFileSystem:
    """Files in ``capacity_bytes`` of flash, opened through at most 16 handles."""

    def __init__(self, capacity_bytes: int = DEFAULT_FLASH_BYTES) -> None:
        """An empty file system of ``capacity_bytes`` [bytes]."""
        self.capacity_bytes = capacity_bytes
        self._files: dict[str, _File] = {}
        self._handles: dict[int, _Handle] = {}

    @property
    def free_bytes(self) -> int:
        """Flash not taken by any file (declared sizes count in full) [bytes]."""
        return self.capacity_bytes - sum(f.size for f in self._files.values())

    def names(self) -> list[str]:
        """Names of all stored files, in creation order."""
        return list(self._files)

    def content(self, name: str) -> bytes | None:
        """A file's bytes (padded to its declared size), or None if there is no such file."""
        stored = self._files.get(name)
        return None if stored is None else stored.content()

    def busy(self, name: str) -> bool:
        """True while ``name`` is open for reading or writing."""
        return any(h.name == name and h.kind != "find" for h in self._handles.values())

    def close_all(self) -> None:
        """Close every handle (a reboot); files being written keep what they got."""
        self._handles.clear()

    def open_write(self, name: str, size: int) -> tuple[int, int]:
        """Create ``name`` of ``size`` bytes: ``(status, handle)``."""
        if not is_valid_filename(name):
            return errors.IllegalFileNameError.code, 0
        if name in self._files:
            return errors.BrickFileExistsError.code, 0
        if len(self._files) >= MAX_FILES:
            return errors.NoMoreFilesError.code, 0
        if size > self.free_bytes:
            return errors.NoSpaceError.code, 0
        status, handle = self._new_handle(_Handle("write", name))
        if status == OK:
            self._files[name] = _File(size)
        return status, handle

    def write(self, handle: int, data: bytes) -> tuple[int, int]:
        """Append ``data`` to the file open for writing on ``handle``: ``(status, written)``."""
        status, opened = self._lookup(handle, "write")
        if opened is None:
            return status, 0
        stored = self._files[opened.name]
        room = stored.size - len(stored.data)
        stored.data += data[:room]
        if len(data) > room:
            return errors.FileFullError.code, room
        return OK, len(data)

    def open_read(self, name: str) -> tuple[int, int, int]:
        """Open ``name`` for reading: ``(status, handle, size)``."""
        stored = self._files.get(name)
        if stored is None:
            return errors.BrickFileNotFoundError.code, 0, 0
        if self.busy(name):
            return errors.FileBusyError.code, 0, 0
        status, handle = self._new_handle(_Handle("read", name))
        return status, handle, stored.size if status == OK else 0

    def read(self, handle: int, n_bytes: int) -> tuple[int, bytes]:
        """Up to ``n_bytes`` from ``handle``: ``(status, data)``; 0x85 when the file ends first."""
        status, opened = self._lookup(handle, "read")
        if opened is None:
            return status, b""
        content = self._files[opened.name].content()
        data = content[opened.position : opened.position + n_bytes]
        opened.position += len(data)
        return (OK if len(data) == n_bytes else errors.EndOfFileError.code), data

    def close(self, handle: int) -> int:
        """Close a file or search ``handle``: the status."""
        status, _ = self._lookup(handle, None)
        if status == OK:
            del self._handles[handle]
        return status

    def delete(self, name: str) -> int:
        """Delete ``name``: the status (0x87 if missing, 0x8B while it is open)."""
        if name not in self._files:
            return errors.BrickFileNotFoundError.code
        if self.busy(name):
            return errors.FileBusyError.code
        del self._files[name]
        return OK

    def find_first(self, pattern: str) -> tuple[int, int, str, int]:
        """Start a search for ``pattern`` (``*.rxe``, ``*.*``): ``(status, handle, name, size)``."""
        if not is_valid_filename(pattern, pattern=True):
            return errors.IllegalFileNameError.code, 0, "", 0
        matches = [n for n in self._files if fnmatch.fnmatchcase(n.lower(), pattern.lower())]
        if not matches:
            return errors.BrickFileNotFoundError.code, 0, "", 0
        status, handle = self._new_handle(_Handle("find", matches=matches))
        if status != OK:
            return status, 0, "", 0
        return self.find_next(handle)

    def find_next(self, handle: int) -> tuple[int, int, str, int]:
        """The next match of the search ``handle``; 0x87 once it is exhausted."""
        status, search = self._lookup(handle, "find")
        if search is None:
            return status, handle, "", 0
        while search.matches:
            name = search.matches.pop(0)
            if name in self._files:  # deleted since the search started: skip it
                return OK, handle, name, self._files[name].size
        return errors.BrickFileNotFoundError.code, handle, "", 0

    def _new_handle(self, opened: _Handle) -> tuple[int, int]:
        free = [h for h in range(MAX_HANDLES) if h not in self._handles]
        if not free:
            return errors.NoMoreHandlesError.code, 0
        self._handles[free[0]] = opened
        return OK, free[0]

    def _lookup(self, handle: int, kind: str | None) -> tuple[int, _Handle | None]:
        if handle >= MAX_HANDLES:
            return errors.IllegalHandleError.code, None
        opened = self._handles.get(handle)
        if opened is None:
            return errors.HandleAlreadyClosedError.code, None
        if kind is not None and opened.kind != kind:
            return errors.IllegalHandleError.code, None
        return OK, opened
