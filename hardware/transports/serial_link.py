"""Bluetooth serial (SPP) link to a brick through pyserial, with the 2-byte length framing."""

from __future__ import annotations

from typing import Protocol

import serial

from hardware.nxt.errors import TransportError
from hardware.transports.base import MAX_RAW_PACKET, FramedStream

DEFAULT_BAUDRATE = 115200


class SerialPort(Protocol):
    """The part of a pyserial port this transport uses (``serial.Serial`` and URL handlers)."""

    timeout: float | None

    def read(self, size: int = ..., /) -> bytes:
        """Up to ``size`` bytes, waiting at most ``timeout`` seconds."""
        ...

    def write(self, data: bytes, /) -> int | None:
        """Write ``data``."""
        ...

    def reset_input_buffer(self) -> None:
        """Discard pending input."""
        ...

    def close(self) -> None:
        """Close the port."""
        ...


class SerialTransport(FramedStream):
    """LCP over Bluetooth SPP (RFCOMM channel 1), which the OS presents as a serial port.

    Operator setup, once per PC and brick:

    1. Switch Bluetooth on on the brick (Bluetooth menu → On/Off → On; Visibility → Visible).
    2. Pair from the PC; the brick asks for a passkey: accept **1234** on the brick and type
       1234 on the PC.
    3. Linux: find the brick's address with ``bluetoothctl devices`` (or ``hcitool scan``), then
       ``sudo rfcomm bind /dev/rfcomm0 <MAC> 1`` and use ``/dev/rfcomm0``; the user needs the
       ``dialout`` group (``sudo usermod -aG dialout $USER``, then log in again).
    4. Windows: Bluetooth settings → More Bluetooth options → COM Ports; use the **outgoing**
       port of the NXT ("NXT 'Dev B'"), e.g. ``COM5``.
    5. macOS: after pairing use ``/dev/tty.NXT-DevB`` (the name follows the brick's name).

    Any pyserial URL also works: ``socket://127.0.0.1:7001`` (a virtual brick or a TCP bridge)
    and ``loop://`` (a loopback, for tests). The baud rate is irrelevant for Bluetooth.
    Bluetooth round trips take 30–150 ms with stalls of seconds: keep loops on the brick.
    """

    def __init__(self, port: SerialPort, *, max_packet: int = MAX_RAW_PACKET) -> None:
        """Wrap an open pyserial ``port``; ``max_packet`` [bytes] bounds raw packets."""
        super().__init__(max_packet=max_packet)
        self._port = port

    @classmethod
    def open(cls, url: str, *, baudrate: int = DEFAULT_BAUDRATE) -> SerialTransport:
        """Open ``url`` (``COM3``, ``/dev/rfcomm0``, ``socket://…``, ``loop://``).

        Raises TransportError when the port does not exist, is busy or not permitted.
        """
        try:
            port = serial.serial_for_url(url, baudrate=baudrate, timeout=0)
        except (serial.SerialException, ValueError) as err:
            raise TransportError(f"cannot open {url!r}: {err}") from err
        return cls(port)

    def close(self) -> None:
        """Close the serial port."""
        self._port.close()

    def _read_some(self, max_bytes: int, timeout_s: float) -> bytes:
        try:
            self._port.timeout = timeout_s
            return self._port.read(max_bytes)
        except serial.SerialException as err:
            raise TransportError(f"serial read failed: {err}") from err

    def _write_all(self, data: bytes) -> None:
        try:
            self._port.write(data)
        except serial.SerialException as err:
            raise TransportError(f"serial write failed: {err}") from err

    def _discard_input(self) -> None:
        try:
            self._port.reset_input_buffer()
        except serial.SerialException as err:
            raise TransportError(f"serial flush failed: {err}") from err
