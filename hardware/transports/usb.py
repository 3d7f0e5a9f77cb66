"""USB link to a brick through pyusb (optional extra ``usb``): one telegram per bulk transfer.

pyusb is imported only inside :meth:`UsbTransport.open`, so the rest of the library works
without it; tests pass any object with pyusb's ``Device.write``/``Device.read`` interface.
"""

from __future__ import annotations

import errno
import math
from collections.abc import Callable, Sequence
from typing import Final, Protocol

from hardware.nxt.errors import ParameterError, ProtocolError, ReplyTimeoutError, TransportError
from hardware.transports.base import Transport

VENDOR_ID: Final = 0x0694
PRODUCT_ID: Final = 0x0002
ENDPOINT_OUT: Final = 0x01
ENDPOINT_IN: Final = 0x82
USB_MAX_TELEGRAM: Final = 64
USB_FILE_CHUNK: Final = 60
WRITE_TIMEOUT_MS: Final = 1000
_LIBUSB_ERROR_TIMEOUT: Final = -7


class UsbDevice(Protocol):
    """The part of ``usb.core.Device`` this transport uses; timeouts in milliseconds."""

    def write(self, endpoint: int, data: bytes, timeout: int, /) -> int:
        """Bulk-write ``data`` to ``endpoint``; returns the bytes written."""
        ...

    def read(self, endpoint: int, size: int, timeout: int, /) -> Sequence[int]:
        """Bulk-read one transfer of at most ``size`` bytes from ``endpoint``."""
        ...


class UsbTransport(Transport):
    """LCP over USB (VID 0x0694, PID 0x0002; bulk OUT 0x01, IN 0x82; 64-byte telegrams).

    USB is not a serial port: it needs ``pip install 'nxtlab[usb]'`` (pyusb) and libusb
    (Debian/Ubuntu ``sudo apt install libusb-1.0-0``; Windows: install the WinUSB driver for the
    NXT with Zadig; macOS ``brew install libusb``). On Linux let the lab user open the device
    with a udev rule, e.g. ``/etc/udev/rules.d/70-lego-nxt.rules``::

        SUBSYSTEM=="usb", ATTRS{idVendor}=="0694", ATTRS{idProduct}=="0002", MODE="0660", GROUP="plugdev"

    then ``sudo udevadm control --reload-rules``, re-plug the brick and add the user to
    ``plugdev``. Round trips are about 2–20 ms. Raw mode (:meth:`send_packet`) carries
    nxtOSEK USB packets, also one per transfer.
    """  # noqa: E501 (the udev rule above must stay on one line to be copied as is)

    max_telegram = USB_MAX_TELEGRAM
    file_chunk = USB_FILE_CHUNK

    def __init__(self, device: UsbDevice, *, release: Callable[[], None] | None = None) -> None:
        """Wrap a configured ``device``; ``release`` is called once by :meth:`close`."""
        self._device: UsbDevice | None = device
        self._release = release

    @classmethod
    def open(cls) -> UsbTransport:
        """Find, configure and claim the first NXT on USB; TransportError with a hint if not."""
        try:
            import usb.core
            import usb.util
        except ImportError as err:
            raise TransportError("USB needs pyusb: pip install 'nxtlab[usb]'") from err
        try:
            device = usb.core.find(idVendor=VENDOR_ID, idProduct=PRODUCT_ID)
            if device is None:
                raise TransportError("no NXT on USB: is it on and plugged in? (udev rule?)")
            device.set_configuration()
            usb.util.claim_interface(device, 0)
        except (usb.core.USBError, usb.core.NoBackendError) as err:
            raise TransportError(
                f"cannot open the NXT on USB (libusb, permissions?): {err}"
            ) from err
        return cls(device, release=lambda: usb.util.dispose_resources(device))

    def send_telegram(self, telegram: bytes) -> None:
        """Send one telegram (2..64 bytes) as one bulk transfer; ParameterError if too long."""
        self._write(telegram, 2)

    def recv_telegram(self, timeout_s: float) -> bytes:
        """One bulk transfer within ``timeout_s`` [s]; ProtocolError on an empty transfer."""
        return self._read(timeout_s)

    def send_packet(self, payload: bytes) -> None:
        """Raw mode: send ``payload`` (1..64 bytes) as one transfer, without LCP checks."""
        self._write(payload, 1)

    def recv_packet(self, timeout_s: float) -> bytes:
        """Raw mode: one transfer within ``timeout_s`` [s]."""
        return self._read(timeout_s)

    def close(self) -> None:
        """Release the device (once)."""
        self._device = None
        release, self._release = self._release, None
        if release is not None:
            release()

    def _open_device(self) -> UsbDevice:
        if self._device is None:
            raise TransportError("the USB transport is closed")
        return self._device

    def _write(self, data: bytes, min_len: int) -> None:
        if not min_len <= len(data) <= self.max_telegram:
            raise ParameterError(f"{len(data)} bytes, USB carries {min_len}..{self.max_telegram}")
        try:
            written = self._open_device().write(ENDPOINT_OUT, data, WRITE_TIMEOUT_MS)
        except OSError as err:
            raise TransportError(f"USB write failed: {err}") from err
        if written != len(data):
            raise TransportError(f"USB wrote {written} of {len(data)} bytes")

    def _read(self, timeout_s: float) -> bytes:
        timeout_ms = max(1, math.ceil(timeout_s * 1000))  # 0 would mean "wait forever"
        try:
            data = bytes(self._open_device().read(ENDPOINT_IN, USB_MAX_TELEGRAM, timeout_ms))
        except OSError as err:
            if _is_timeout(err):
                raise ReplyTimeoutError(f"no USB transfer within {timeout_ms} ms") from err
            raise TransportError(f"USB read failed: {err}") from err
        if not data:
            raise ProtocolError("empty USB transfer")
        return data


def _is_timeout(err: OSError) -> bool:
    """pyusb ≥ 1.1 raises USBTimeoutError; older versions and backends set ETIMEDOUT."""
    named = any(cls.__name__ == "USBTimeoutError" for cls in type(err).__mro__)
    code = getattr(err, "backend_error_code", None)
    return named or err.errno == errno.ETIMEDOUT or code == _LIBUSB_ERROR_TIMEOUT
