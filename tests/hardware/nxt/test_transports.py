"""Transports: pyserial loop:// and socket://, TCP, and USB against a fake pyusb device."""

from __future__ import annotations

import errno
import socket
import sys
import threading

import pytest
import serial

from hardware.nxt import telegrams
from hardware.nxt.brick import Brick
from hardware.nxt.errors import ParameterError, ProtocolError, ReplyTimeoutError, TransportError
from hardware.transports.base import open_transport
from hardware.transports.serial_link import SerialTransport
from hardware.transports.tcp import TcpTransport
from hardware.transports.usb import ENDPOINT_IN, ENDPOINT_OUT, UsbTransport
from tests.hardware.nxt.fakes import FakeUsbDevice, TcpBrick, hexb

SET_A_75 = "80 04 00 4b 05 01 00 20 00 00 00 00"
BATTERY_REPLY = hexb("02 0b 00 a3 1e")


def _loop() -> tuple[serial.Serial, SerialTransport]:
    port = serial.serial_for_url("loop://", timeout=0)
    return port, SerialTransport(port)


def _battery_brick(telegram: bytes) -> bytes | None:
    return BATTERY_REPLY if telegram == telegrams.get_battery_level() else None


def test_serial_transport_frames_the_documented_bytes() -> None:
    """On the wire: the 2-byte little-endian length, then the telegram (§5 Bluetooth vectors)."""
    port, transport = _loop()
    with transport:
        transport.send_telegram(hexb(SET_A_75))
        assert port.read(14) == hexb("0c 00 " + SET_A_75)
        transport.send_telegram(telegrams.get_output_state(0))
        assert port.read(5) == hexb("03 00 00 06 00")


def test_loop_url_round_trips_telegrams() -> None:
    """open_transport("loop://") is a serial transport; what goes out comes back whole."""
    with open_transport("loop://") as transport:
        assert isinstance(transport, SerialTransport)
        transport.send_telegram(BATTERY_REPLY)
        transport.send_telegram(hexb("02 0d 00 c0 27 09 00"))
        assert transport.recv_telegram(1.0) == BATTERY_REPLY
        assert transport.recv_telegram(1.0) == hexb("02 0d 00 c0 27 09 00")


def test_a_frame_cut_by_a_timeout_is_completed_by_the_next_read() -> None:
    """Bytes already received are kept: the rest of a late frame is not read as a length."""
    port, transport = _loop()
    with transport:
        port.write(hexb("05 00 02 0b"))
        with pytest.raises(ReplyTimeoutError):
            transport.recv_telegram(0.01)
        port.write(hexb("00 a3 1e"))
        assert transport.recv_telegram(1.0) == BATTERY_REPLY


@pytest.mark.parametrize("junk", ["00 00 02 0b 00", "7f 00 02 0b 00", "ff ff 01 02 03"])
def test_an_impossible_length_raises_and_flushes_the_input(junk: str) -> None:
    """Length 0 or over 126: ProtocolError, the junk behind it is gone, the next frame reads."""
    port, transport = _loop()
    with transport:
        port.write(hexb(junk))
        with pytest.raises(ProtocolError, match="impossible frame length"):
            transport.recv_telegram(1.0)
        port.write(hexb("05 00") + BATTERY_REPLY)
        assert transport.recv_telegram(1.0) == BATTERY_REPLY


def test_raw_packets_carry_longer_payloads_without_lcp_checks() -> None:
    """Raw (nxtOSEK) mode: the same framing, its own limit; telegrams stay ≤ 126 bytes."""
    port, transport = _loop()
    with transport:
        packet = bytes(range(200))
        transport.send_packet(packet)
        assert port.read(202) == hexb("c8 00") + packet
        port.write(hexb("c8 00") + packet)
        assert transport.recv_packet(1.0) == packet
        with pytest.raises(ParameterError):
            transport.send_telegram(packet)
        with pytest.raises(ParameterError):
            transport.send_packet(b"")
        assert port.read(1) == b""


def test_a_closed_serial_port_raises_transport_error() -> None:
    """I/O on a closed port is a TransportError, not a pyserial exception."""
    _, transport = _loop()
    transport.close()
    with pytest.raises(TransportError):
        transport.send_telegram(telegrams.get_battery_level())
    with pytest.raises(TransportError):
        transport.recv_telegram(0.01)


def test_a_missing_serial_port_raises_transport_error() -> None:
    """A device path that does not exist is refused with TransportError."""
    with pytest.raises(TransportError, match="cannot open"):
        open_transport("/dev/nxtlab-no-such-port")


def test_brick_over_pyserial_socket_url() -> None:
    """socket:// through pyserial against a fake brick that dribbles its reply byte by byte."""
    with TcpBrick(_battery_brick) as fake, open_transport(fake.url("socket")) as transport:
        brick = Brick(transport)
        brick.set_output_state(0, 75, 0x05, 1, 0, 0x20, 0)
        assert brick.get_battery_level_mv() == 7843
    assert fake.received == [hexb("0c 00 " + SET_A_75), hexb("02 00 00 0b")]


def test_brick_over_tcp_url() -> None:
    """tcp://host:port uses the TCP transport with the same framing."""
    with TcpBrick(_battery_brick) as fake, open_transport(fake.url("tcp")) as transport:
        assert isinstance(transport, TcpTransport)
        assert Brick(transport).get_battery_level_mv() == 7843
        with pytest.raises(ReplyTimeoutError):
            transport.recv_telegram(0.01)
    assert fake.received == [hexb("02 00 00 0b")]


def test_tcp_peer_closing_raises_transport_error() -> None:
    """A brick that hangs up is a TransportError."""
    server = socket.create_server(("127.0.0.1", 0))
    with server:
        closer = threading.Thread(target=lambda: server.accept()[0].close())
        closer.start()
        with TcpTransport.connect("127.0.0.1", server.getsockname()[1]) as transport:
            closer.join(5.0)
            with pytest.raises(TransportError, match="closed"):
                transport.recv_telegram(5.0)


@pytest.mark.parametrize("url", ["tcp://127.0.0.1", "tcp://:7001", "tcp://host:notaport"])
def test_bad_tcp_urls_are_refused(url: str) -> None:
    """A tcp:// URL needs a host and a numeric port."""
    with pytest.raises(ParameterError):
        open_transport(url)


def test_tcp_connection_refused() -> None:
    """Nobody listening: TransportError."""
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    server.close()
    with pytest.raises(TransportError, match="cannot connect"):
        open_transport(f"tcp://127.0.0.1:{port}")


def test_usb_without_pyusb_explains_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    """open_transport("usb") without pyusb points at the optional extra."""
    monkeypatch.setitem(sys.modules, "usb", None)
    monkeypatch.setitem(sys.modules, "usb.core", None)
    with pytest.raises(TransportError, match=r"nxtlab\[usb\]"):
        open_transport("usb")


def test_brick_over_usb_uses_bulk_endpoints_and_64_byte_reads() -> None:
    """One telegram per transfer on OUT 0x01, replies read 64 bytes from IN 0x82."""
    device = FakeUsbDevice({telegrams.get_battery_level(): BATTERY_REPLY})
    brick = Brick(UsbTransport(device), timeout_s=0.25)
    assert brick.get_battery_level_mv() == 7843
    assert device.written == [(ENDPOINT_OUT, hexb("00 0b"), 1000)]
    assert device.reads == [(ENDPOINT_IN, 64, 250)]
    assert (brick.write_chunk, brick.read_chunk) == (60, 58)


def test_usb_timeouts_and_errors() -> None:
    """USBTimeoutError or ETIMEDOUT → ReplyTimeoutError; other errors → TransportError."""
    device = FakeUsbDevice()
    transport = UsbTransport(device)
    with pytest.raises(ReplyTimeoutError):
        transport.recv_telegram(0.0)
    assert device.reads[-1][2] == 1  # never 0, which pyusb reads as "forever"
    for error in (OSError(errno.ETIMEDOUT, "timed out"), _backend_timeout()):
        device.read_error = error
        with pytest.raises(ReplyTimeoutError):
            transport.recv_telegram(0.1)
    device.read_error = OSError(errno.EIO, "I/O error")
    with pytest.raises(TransportError):
        transport.recv_telegram(0.1)


def test_usb_refuses_oversized_and_empty_transfers() -> None:
    """A telegram over 64 bytes is refused before sending; an empty transfer is a ProtocolError."""
    device = FakeUsbDevice({hexb("00 0b"): b""})
    transport = UsbTransport(device)
    with pytest.raises(ParameterError):
        transport.send_telegram(bytes(65))
    assert device.written == []
    transport.send_telegram(hexb("00 0b"))
    with pytest.raises(ProtocolError, match="empty"):
        transport.recv_telegram(0.1)


def test_usb_raw_packets_and_close() -> None:
    """Raw packets are single transfers too; close releases once, then I/O fails."""
    released: list[bool] = []
    device = FakeUsbDevice({b"\x07": b"\x08\x09"})
    transport = UsbTransport(device, release=lambda: released.append(True))
    transport.send_packet(b"\x07")
    assert transport.recv_packet(0.1) == b"\x08\x09"
    transport.close()
    transport.close()
    assert released == [True]
    with pytest.raises(TransportError, match="closed"):
        transport.send_telegram(hexb("00 0b"))


class _BackendTimeout(OSError):
    backend_error_code = -7


def _backend_timeout() -> OSError:
    return _BackendTimeout("LIBUSB_ERROR_TIMEOUT")
