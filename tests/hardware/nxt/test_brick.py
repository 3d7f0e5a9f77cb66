"""Brick against a scripted transport: exact bytes, resynchronisation, pipelining, file transfer."""

from __future__ import annotations

import threading
from collections.abc import Iterator

import pytest

from hardware.nxt import errors
from hardware.nxt.brick import Brick, LatencyStats, LatencySummary
from hardware.nxt.errors import ParameterError, ProtocolError, ReplyTimeoutError
from hardware.nxt.lcp import Opcode, OutputMode, RegulationMode, RunState
from hardware.transports.base import Transport
from tests.hardware.nxt.fakes import FileBrick, ScriptedTransport, hexb, name_hex
from tests.hardware.nxt.test_lcp import MESSAGE_REPLY, OUTPUT_STATE_REPLY

BATTERY = "00 0b"


class FakeClock:
    """Monotonic seconds that advance only when told: each call returns the next value."""

    def __init__(self, *values: float) -> None:
        self.values = list(values)

    def __call__(self) -> float:
        return self.values.pop(0)


@pytest.fixture
def link() -> Iterator[ScriptedTransport]:
    """A scripted Bluetooth-sized transport that must be used up by the end of the test."""
    transport = ScriptedTransport()
    yield transport
    transport.assert_done()


@pytest.fixture
def brick(link: ScriptedTransport) -> Brick:
    """A Brick over the scripted link; resync drains wait on the script, not the clock."""
    return Brick(link, timeout_s=0.5, drain_s=0.0)


def test_direct_commands_send_the_documented_bytes(link: ScriptedTransport, brick: Brick) -> None:
    """The §5 vectors through the driver: exact bytes out, typed values back."""
    link.expect("00 06 00", OUTPUT_STATE_REPLY).expect(BATTERY, "02 0b 00 a3 1e")
    link.expect("00 0d", "02 0d 00 c0 27 09 00").expect("00 13 00 01 01", MESSAGE_REPLY)
    link.expect("00 0a 00 01", "02 0a 00").expect("00 01", "02 01 00")
    link.expect("00 00 " + name_hex("genctl.rxe"), "02 00 00")
    link.expect("01 88", "02 88 00 7c 01 1d 01")
    assert brick.get_output_state(0).rotation_count_deg == -56
    assert brick.get_battery_level_mv() == 7843
    assert brick.keep_alive() == 600000
    assert brick.message_read(0, 1, True) == "12 34"
    brick.reset_motor_position(0, relative=True)
    brick.stop_program()
    brick.start_program("genctl.rxe")
    assert brick.get_firmware_version().firmware == "1.29"


def test_set_output_state_is_pipelined_without_waiting(
    link: ScriptedTransport, brick: Brick
) -> None:
    """No-reply commands go out at once and never read a reply."""
    link.expect("80 04 00 4b 05 01 00 20 00 00 00 00")
    link.expect("80 04 00 9c 01 00 00 20 00 00 00 00")
    link.expect("80 04 00 00 03 00 00 20 00 00 00 00")
    link.expect("80 03 b8 01 c8 00")
    on_reg = OutputMode.MOTORON | OutputMode.REGULATED
    brick.set_output_state(0, 75, on_reg, RegulationMode.MOTOR_SPEED, 0, RunState.RUNNING, 0)
    brick.set_output_state(0, -100, OutputMode.MOTORON)
    brick.set_output_state(0, 0)
    brick.play_tone(440, 200)
    assert link.recv_calls == 0


def test_no_reply_command_goes_out_while_a_reply_is_awaited() -> None:
    """A motor command is not held back by another thread's outstanding request."""
    link = BlockingLink()
    brick = Brick(link, timeout_s=5.0)
    result: list[int] = []
    worker = threading.Thread(target=lambda: result.append(brick.get_battery_level_mv()))
    worker.start()
    assert link.request_sent.wait(5.0)
    brick.set_output_state(1, 30)
    worker.join(5.0)
    assert result == [7843]
    assert link.sent == [hexb(BATTERY), hexb("80 04 01 1e 03 00 00 20 00 00 00 00")]


class BlockingLink(Transport):
    """Answers GETBATTERYLEVEL only after a second telegram (the no-reply one) has been sent."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []
        self.request_sent = threading.Event()
        self.second_sent = threading.Event()

    def send_telegram(self, telegram: bytes) -> None:
        self.sent.append(telegram)
        (self.second_sent if self.request_sent.is_set() else self.request_sent).set()

    def recv_telegram(self, timeout_s: float) -> bytes:
        if not self.second_sent.wait(timeout_s):
            raise ReplyTimeoutError("the no-reply command never went out")
        return hexb("02 0b 00 a3 1e")

    def close(self) -> None:
        pass


def test_a_late_reply_is_not_taken_for_the_next_one(link: ScriptedTransport, brick: Brick) -> None:
    """After a timeout the stale reply is drained before the next request."""
    link.expect(BATTERY, None)
    with pytest.raises(ReplyTimeoutError):
        brick.get_battery_level_mv()
    link.deliver("02 0b 00 a3 1e")  # the first reply, late: 7843 mV
    link.expect(BATTERY, "02 0b 00 40 1f")  # the fresh one: 8000 mV
    assert brick.get_battery_level_mv() == 8000
    assert brick.latency.summary().timeouts == 1


def test_a_wrong_opcode_reply_raises_and_resynchronises(
    link: ScriptedTransport, brick: Brick
) -> None:
    """A reply to another command is refused, and what follows it is drained."""
    link.expect(BATTERY, "02 0d 00 c0 27 09 00")
    with pytest.raises(ProtocolError, match="KEEPALIVE"):
        brick.get_battery_level_mv()
    link.deliver("02 0b 00 a3 1e")  # the battery reply, behind the stray one
    link.expect("00 0d", "02 0d 00 c0 27 09 00")
    assert brick.keep_alive() == 600000


def test_an_impossible_length_resynchronises(link: ScriptedTransport, brick: Brick) -> None:
    """A transport's ProtocolError (lost framing) propagates; later junk is drained."""
    link.expect(BATTERY, ProtocolError("impossible frame length 0"))
    with pytest.raises(ProtocolError, match="impossible"):
        brick.get_battery_level_mv()
    link.deliver("02 0b 00 a3 1e")
    link.expect(BATTERY, "02 0b 00 a3 1e")
    assert brick.get_battery_level_mv() == 7843


def test_a_truncated_reply_raises(link: ScriptedTransport, brick: Brick) -> None:
    """A reply cut short is a ProtocolError, not garbage values."""
    link.expect("00 06 00", OUTPUT_STATE_REPLY[:-3])
    with pytest.raises(ProtocolError, match="24 bytes, expected 25"):
        brick.get_output_state(0)


def test_status_errors_raise_without_resync(link: ScriptedTransport, brick: Brick) -> None:
    """A failed status is a clean answer: it raises its class; no drain follows."""
    link.expect("00 01", "02 01 ec")
    with pytest.raises(errors.NoActiveProgramError):
        brick.stop_program()
    link.expect(BATTERY, "02 0b 00 a3 1e")
    assert brick.get_battery_level_mv() == 7843
    assert link.recv_calls == 2


def test_message_read_returns_none_on_an_empty_queue(link: ScriptedTransport, brick: Brick) -> None:
    """Status 0x40 means no message, not an error."""
    link.expect("00 13 0a 00 01", "02 13 40 00 00" + " 00" * 59)
    assert brick.message_read(10) is None


def test_message_write_and_device_info(link: ScriptedTransport, brick: Brick) -> None:
    """MESSAGEWRITE waits for the reply by default; GETDEVICEINFO parses."""
    link.expect("00 09 01 04 31 32 33 00", "02 09 00")
    info = "02 9b 00 " + b"lab7".ljust(15, b"\0").hex(" ") + " 00 16 53 01 02 03 00" + " 00" * 8
    link.expect("01 9b", info)
    brick.message_write(1, "123")
    assert brick.get_device_info().name == "lab7"


def test_bad_parameters_send_nothing(link: ScriptedTransport, brick: Brick) -> None:
    """Out-of-range values are refused before the transport sees a byte."""
    with pytest.raises(ParameterError, match="power_pct"):
        brick.set_output_state(0, 120)
    with pytest.raises(ParameterError, match="inbox"):
        brick.message_write(10, "x")
    with pytest.raises(ParameterError, match=r"15\.3"):
        brick.upload("no_extension", b"data")
    with pytest.raises(ParameterError, match="n_bytes"):
        brick.read(1, 121)
    with pytest.raises(ParameterError, match="len"):
        brick.write(1, bytes(124))
    assert link.sent == []


def test_find_files(link: ScriptedTransport, brick: Brick) -> None:
    """FINDFIRST then FINDNEXT until the brick says file not found."""
    link.expect("01 86 " + name_hex("*.rxe"), "02 86 00 01 " + name_hex("a.rxe") + " 10 00 00 00")
    link.expect("01 87 01", "02 87 87 01 " + name_hex("") + " 00 00 00 00")
    assert brick.find_first("*.rxe").name == "a.rxe"
    with pytest.raises(errors.BrickFileNotFoundError):
        brick.find_next(1)


def test_upload_sends_delete_openwrite_write_close(link: ScriptedTransport, brick: Brick) -> None:
    """The exact upload sequence; a missing file is fine for the DELETE."""
    link.expect("01 85 " + name_hex("a.rxe"), "02 85 87 " + name_hex("a.rxe"))
    link.expect("01 81 " + name_hex("a.rxe") + " 05 00 00 00", "02 81 00 01")
    link.expect("01 83 01 68 65 6c 6c 6f", "02 83 00 01 05 00")
    link.expect("01 84 01", "02 84 00 01")
    brick.upload("a.rxe", b"hello")


def test_upload_closes_the_handle_when_a_write_fails(link: ScriptedTransport, brick: Brick) -> None:
    """A failing WRITE still closes the file, and its error surfaces."""
    link.expect("01 85 " + name_hex("a.rxe"), "02 85 00 " + name_hex("a.rxe"))
    link.expect("01 81 " + name_hex("a.rxe") + " 02 00 00 00", "02 81 00 03")
    link.expect("01 83 03 68 69", "02 83 82 03 00 00")
    link.expect("01 84 03", "02 84 00 03")
    with pytest.raises(errors.NoSpaceError):
        brick.upload("a.rxe", b"hi")


@pytest.mark.parametrize(
    ("max_telegram", "file_chunk", "writes", "reads"),
    [(126, 118, [118, 118, 64], [118, 118, 64]), (64, 60, [60] * 5, [58] * 5 + [10])],
    ids=["bluetooth", "usb"],
)
def test_upload_download_round_trip(
    max_telegram: int, file_chunk: int, writes: list[int], reads: list[int]
) -> None:
    """300 bytes go up in link-sized chunks, come back identical, and replace an old file."""
    fs = FileBrick(max_telegram=max_telegram, file_chunk=file_chunk)
    fs.files["prog.rxe"] = b"old"
    brick = Brick(fs)
    data = bytes(range(256)) + bytes(44)
    brick.upload("prog.rxe", data)
    assert fs.files == {"prog.rxe": data}
    assert [len(args) - 1 for op, args in fs.log if op == Opcode.WRITE] == writes
    assert [op for op, _ in fs.log][:2] == [Opcode.DELETE, Opcode.OPENWRITE]
    fs.log.clear()
    assert brick.download("prog.rxe") == data
    assert [
        int.from_bytes(args[1:3], "little") for op, args in fs.log if op == Opcode.READ
    ] == reads
    assert fs.log[-1][0] == Opcode.CLOSE


def test_download_of_a_missing_file(link: ScriptedTransport, brick: Brick) -> None:
    """OPENREAD's 0x87 surfaces as BrickFileNotFoundError; nothing else is sent."""
    link.expect("01 80 " + name_hex("log.txt"), "02 80 87 00 00 00 00 00")
    with pytest.raises(errors.BrickFileNotFoundError):
        brick.download("log.txt")


def test_empty_file_round_trip() -> None:
    """A zero-byte file uploads (no WRITE) and downloads (no READ)."""
    fs = FileBrick()
    brick = Brick(fs)
    brick.upload("e.txt", b"")
    assert brick.download("e.txt") == b""
    assert Opcode.WRITE not in [op for op, _ in fs.log]


def test_latency_statistics_per_transaction(link: ScriptedTransport) -> None:
    """Each transaction's start and round trip are kept; a timeout counts apart."""
    clock = FakeClock(10.0, 10.030, 11.0, 11.150, 12.0)
    brick = Brick(link, clock=clock, drain_s=0.0)
    link.expect(BATTERY, "02 0b 00 a3 1e").expect("00 0d", "02 0d 00 c0 27 09 00")
    link.expect(BATTERY, None)
    brick.get_battery_level_mv()
    brick.keep_alive()
    with pytest.raises(ReplyTimeoutError):
        brick.get_battery_level_mv()
    assert [start for start, _ in brick.latency.recent()] == [10.0, 11.0]
    summary = brick.latency.summary()
    assert (summary.count, summary.timeouts) == (2, 1)
    assert summary.p50_s == pytest.approx(0.030)
    assert summary.max_s == pytest.approx(0.150)


def test_latency_percentiles_nearest_rank() -> None:
    """1..100 ms: p50 is 50 ms, p99 99 ms, max 100 ms; an empty record is all zeros."""
    stats = LatencyStats()
    assert stats.summary() == LatencySummary(0, 0, 0.0, 0.0, 0.0)
    for ms in range(100, 0, -1):
        stats.record(float(ms), ms / 1000)
    summary = stats.summary()
    assert (summary.count, summary.p50_s, summary.p99_s, summary.max_s) == (100, 0.05, 0.099, 0.1)


def test_latency_window_keeps_the_recent_transactions() -> None:
    """Percentiles follow the recent window; count and max cover everything."""
    stats = LatencyStats(window=3)
    for duration_s in (5.0, 0.1, 0.1, 0.1):
        stats.record(0.0, duration_s)
    assert stats.summary() == LatencySummary(4, 0, 0.1, 0.1, 5.0)
    assert len(stats.recent()) == 3
