"""The LCP codec: every test vector of the hardware doc §5, the status table, refusals."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from hardware.nxt import errors, lcp, replies, telegrams
from hardware.nxt.errors import LcpStatusError, NxtError, ParameterError, ProtocolError
from hardware.nxt.lcp import Opcode, OutputMode, RegulationMode, RunState
from hardware.transports.base import frame
from tests.hardware.nxt.fakes import hexb, name_hex

ON_REG = OutputMode.MOTORON | OutputMode.REGULATED
ON_BRAKE = OutputMode.MOTORON | OutputMode.BRAKE
OUTPUT_STATE_REPLY = "02 06 00 00 4b 05 01 00 20 00 00 00 00 d2 04 00 00 d2 04 00 00 c8 ff ff ff"
MESSAGE_REPLY = "02 13 00 01 06 31 32 20 33 34 00" + " 00" * 53
DOC_STATUS_CODES = [
    0x20, 0x40, 0x81, 0x82, 0x83, 0x84, 0x85, 0x86, 0x87, 0x88, 0x89, 0x8A, 0x8B, 0x8C, 0x8D,
    0x8E, 0x8F, 0x90, 0x91, 0x92, 0x93, 0xBD, 0xBE, 0xBF, 0xC0, 0xDD, 0xDE, 0xDF, 0xE0, 0xEC,
    0xED, 0xEE, 0xEF, 0xF0, 0xFB, 0xFF,
]  # fmt: skip


def test_set_output_state_speed_regulated_no_reply() -> None:
    """A, 75, ON|REG, SPEED, RUNNING, no reply — as in §5."""
    telegram = telegrams.set_output_state(
        0, 75, ON_REG, RegulationMode.MOTOR_SPEED, 0, RunState.RUNNING, 0, reply=False
    )
    assert telegram == hexb("80 04 00 4b 05 01 00 20 00 00 00 00")


def test_set_output_state_over_bluetooth_carries_the_length_prefix() -> None:
    """The same telegram framed for Bluetooth: 0c 00 in front."""
    telegram = telegrams.set_output_state(
        0, 75, ON_REG, RegulationMode.MOTOR_SPEED, 0, RunState.RUNNING, 0, reply=False
    )
    assert frame(telegram) == hexb("0c 00 80 04 00 4b 05 01 00 20 00 00 00 00")


def test_set_output_state_full_reverse_open_loop() -> None:
    """A, −100, ON, open loop: power is a signed byte."""
    telegram = telegrams.set_output_state(
        0, -100, OutputMode.MOTORON, 0, 0, RunState.RUNNING, 0, reply=False
    )
    assert telegram == hexb("80 04 00 9c 01 00 00 20 00 00 00 00")


def test_set_output_state_zero_power_braked() -> None:
    """A, 0, ON|BRAKE: the open-loop stop."""
    telegram = telegrams.set_output_state(0, 0, ON_BRAKE, 0, 0, RunState.RUNNING, 0, reply=False)
    assert telegram == hexb("80 04 00 00 03 00 00 20 00 00 00 00")


def test_get_output_state_request_plain_and_framed() -> None:
    """GETOUTPUTSTATE A, and its Bluetooth frame."""
    assert telegrams.get_output_state(0) == hexb("00 06 00")
    assert frame(telegrams.get_output_state(0)) == hexb("03 00 00 06 00")


def test_get_output_state_reply_parses_counters() -> None:
    """Tacho 1234, block 1234, rotation −56, and the echoed settings."""
    state = replies.parse_output_state(hexb(OUTPUT_STATE_REPLY))
    assert state == replies.OutputState(
        port=0, power_pct=75, mode=ON_REG, regulation=RegulationMode.MOTOR_SPEED,
        turn_ratio=0, run_state=RunState.RUNNING, tacho_limit_deg=0, tacho_count_deg=1234,
        block_tacho_count_deg=1234, rotation_count_deg=-56,
    )  # fmt: skip


def test_reset_motor_position_absolute_and_relative() -> None:
    """RESETMOTORPOSITION A: relative flag 0 / 1."""
    assert telegrams.reset_motor_position(0, False) == hexb("00 0a 00 00")
    assert telegrams.reset_motor_position(0, True) == hexb("00 0a 00 01")


def test_battery_level() -> None:
    """GETBATTERYLEVEL and its reply, 7843 mV."""
    assert telegrams.get_battery_level() == hexb("00 0b")
    assert replies.parse_battery_level(hexb("02 0b 00 a3 1e")) == 7843


def test_keep_alive() -> None:
    """KEEPALIVE and its reply, a sleep limit of 600000 ms."""
    assert telegrams.keep_alive() == hexb("00 0d")
    assert replies.parse_keep_alive(hexb("02 0d 00 c0 27 09 00")) == 600000


def test_message_read() -> None:
    """MESSAGEREAD remote 0, local 1, remove; the reply "12 34" (size 6 with its NUL)."""
    assert telegrams.message_read(0, 1, True) == hexb("00 13 00 01 01")
    assert replies.parse_message_read(hexb(MESSAGE_REPLY)) == replies.MailboxMessage(1, "12 34")


def test_start_program() -> None:
    """STARTPROGRAM "genctl.rxe": 20-byte zero-padded name."""
    expected = "00 00 67 65 6e 63 74 6c 2e 72 78 65 00" + " 00" * 9
    assert telegrams.start_program("genctl.rxe") == hexb(expected)


def test_stop_program() -> None:
    """STOPPROGRAM."""
    assert telegrams.stop_program() == hexb("00 01")


def test_firmware_version() -> None:
    """GETFIRMWAREVERSION: protocol 1.124, firmware 1.29."""
    assert telegrams.get_firmware_version() == hexb("01 88")
    version = replies.parse_firmware_version(hexb("02 88 00 7c 01 1d 01"))
    assert (version.protocol, version.firmware) == ("1.124", "1.29")


def test_system_command_telegrams() -> None:
    """File commands use type 0x01 and the documented layouts."""
    assert telegrams.open_read("log.txt") == hexb("01 80 " + name_hex("log.txt"))
    assert telegrams.open_write("a.rxe", 300) == hexb("01 81 " + name_hex("a.rxe") + " 2c 01 00 00")
    assert telegrams.read(3, 118) == hexb("01 82 03 76 00")
    assert telegrams.write(3, b"\x01\x02") == hexb("01 83 03 01 02")
    assert telegrams.close(3) == hexb("01 84 03")
    assert telegrams.delete("a.rxe") == hexb("01 85 " + name_hex("a.rxe"))
    assert telegrams.find_first("*.rxe") == hexb("01 86 " + name_hex("*.rxe"))
    assert telegrams.find_next(2) == hexb("01 87 02")
    assert telegrams.get_device_info() == hexb("01 9b")
    assert telegrams.get_current_program_name() == hexb("00 11")


def test_no_reply_flag_sets_bit_7_of_the_type() -> None:
    """Direct and system commands without reply: 0x80 / 0x81."""
    assert telegrams.play_tone(440, 200, reply=False) == hexb("80 03 b8 01 c8 00")
    assert telegrams.message_write(1, "hi", reply=False) == hexb("80 09 01 03 68 69 00")
    assert telegrams.keep_alive(reply=False) == hexb("80 0d")


def test_system_replies_parse() -> None:
    """OPENREAD, READ, WRITE, CLOSE, FINDFIRST, DELETE and GETDEVICEINFO replies."""
    assert replies.parse_open_read(hexb("02 80 00 05 10 00 00 00")) == replies.OpenedFile(5, 16)
    assert replies.parse_open_write(hexb("02 81 00 07")) == 7
    assert replies.parse_read(hexb("02 82 00 05 03 00 61 62 63")) == (5, b"abc")
    assert replies.parse_write(hexb("02 83 00 05 03 00")) == (5, 3)
    assert replies.parse_close(hexb("02 84 00 05")) == 5
    assert replies.parse_delete(hexb("02 85 00 " + name_hex("a.rxe"))) == "a.rxe"
    found = replies.parse_find(hexb("02 86 00 01 " + name_hex("genctl.rxe") + " 00 0c 00 00"))
    assert found == replies.FileEntry(1, "genctl.rxe", 3072)
    info_reply = "02 9b 00 " + b"NXT".ljust(15, b"\0").hex(" ") + " 00 16 53 0a 0b 0c 00"
    info = replies.parse_device_info(hexb(info_reply + " 00 00 00 00 40 e2 01 00"))
    assert info == replies.BrickInfo("NXT", "00:16:53:0A:0B:0C", 0, 123456)
    name_reply = "02 11 00 " + name_hex("genctl.rxe")
    assert replies.parse_current_program_name(hexb(name_reply)) == "genctl.rxe"


def test_bootcmd_cannot_be_built() -> None:
    """0x97 (BOOTCMD, erases the firmware) is no opcode of ours."""
    assert 0x97 not in {int(op) for op in Opcode}
    with pytest.raises(ValueError, match="151"):
        Opcode(0x97)


def test_status_table_covers_every_documented_code_with_its_own_class() -> None:
    """Every status code of §4 (but success) maps to a distinct LcpStatusError subclass."""
    assert sorted(lcp.STATUS_ERRORS) == DOC_STATUS_CODES
    classes = list(lcp.STATUS_ERRORS.values())
    assert len(set(classes)) == len(classes)
    assert all(issubclass(cls, LcpStatusError) and cls is not LcpStatusError for cls in classes)


@pytest.mark.parametrize("code", DOC_STATUS_CODES, ids=lambda c: f"0x{c:02X}")
def test_status_code_raises_a_fresh_instance_of_its_class(code: int) -> None:
    """A failed reply raises its own class, a new instance each time, with opcode and status."""
    reply = hexb(f"02 0b {code:02x} 00 00")
    raised = []
    for _ in range(2):
        with pytest.raises(lcp.STATUS_ERRORS[code]) as info:
            replies.parse_battery_level(reply)
        raised.append(info.value)
    assert raised[0] is not raised[1]
    assert isinstance(raised[0], NxtError)
    assert (raised[0].status, raised[0].opcode, type(raised[0]).code) == (code, 0x0B, code)


def test_well_known_status_classes() -> None:
    """The codes a driver handles by name map to the expected classes."""
    assert lcp.STATUS_ERRORS[0x40] is errors.MailboxEmptyError
    assert lcp.STATUS_ERRORS[0x87] is errors.BrickFileNotFoundError
    assert lcp.STATUS_ERRORS[0xEC] is errors.NoActiveProgramError
    assert lcp.STATUS_ERRORS[0x8F] is errors.BrickFileExistsError


def test_undocumented_status_raises_the_base_class() -> None:
    """A code outside the table still raises, as a plain LcpStatusError."""
    with pytest.raises(LcpStatusError) as info:
        replies.parse_battery_level(hexb("02 0b 01 00 00"))
    assert type(info.value) is LcpStatusError
    assert info.value.status == 0x01


def test_an_error_reply_may_be_short() -> None:
    """The status is read before the length: a 3-byte error reply raises its status error."""
    with pytest.raises(errors.NoActiveProgramError):
        replies.parse_message_read(hexb("02 13 ec"))


@pytest.mark.parametrize(
    ("reply", "match"),
    [
        ("02 0b", "truncated"),
        ("", "truncated"),
        ("02 0b 00 a3", "4 bytes, expected 5"),
        ("02 0b 00 a3 1e 00", "6 bytes, expected 5"),
        ("02 0d 00 c0 27 09 00", "reply to KEEPALIVE while waiting for GETBATTERYLEVEL"),
        ("02 55 00 00 00", "unknown opcode 0x55"),
        ("00 0b 00 a3 1e", "not a reply"),
    ],
)
def test_malformed_battery_replies_raise_protocol_error(reply: str, match: str) -> None:
    """Truncated, lying length, wrong opcode, unknown opcode, not a reply."""
    with pytest.raises(ProtocolError, match=match):
        replies.parse_battery_level(hexb(reply))


def test_read_reply_with_a_lying_count() -> None:
    """READ says 10 bytes but carries 3."""
    with pytest.raises(ProtocolError, match="claims 10 bytes but carries 3"):
        replies.parse_read(hexb("02 82 00 05 0a 00 61 62 63"))
    with pytest.raises(ProtocolError, match="truncated"):
        replies.parse_read(hexb("02 82 00 05 0a"))


def test_message_read_reply_with_an_impossible_size() -> None:
    """MESSAGEREAD claims 60 bytes in a 59-byte field."""
    with pytest.raises(ProtocolError, match="claims 60"):
        replies.parse_message_read(hexb("02 13 00 01 3c" + " 00" * 59))


def test_output_state_with_an_unknown_run_state() -> None:
    """A run state outside the documented set is a protocol error, not a crash."""
    bad = OUTPUT_STATE_REPLY.replace("01 00 20 00", "01 00 30 00", 1)
    with pytest.raises(ProtocolError, match="GETOUTPUTSTATE"):
        replies.parse_output_state(hexb(bad))


def test_empty_message_and_message_without_size() -> None:
    """A message of just its NUL is the empty string; the largest fits 58 characters."""
    assert telegrams.message_write(0, "") == hexb("00 09 00 01 00")
    assert len(telegrams.message_write(9, "x" * 58)) == 2 + 2 + 59


@pytest.mark.parametrize(
    "build",
    [
        lambda: telegrams.set_output_state(0, 101, 1, 0, 0, 0x20, 0),
        lambda: telegrams.set_output_state(0, -101, 1, 0, 0, 0x20, 0),
        lambda: telegrams.set_output_state(3, 0, 1, 0, 0, 0x20, 0),
        lambda: telegrams.set_output_state(0, 0, 8, 0, 0, 0x20, 0),
        lambda: telegrams.set_output_state(0, 0, 1, 3, 0, 0x20, 0),
        lambda: telegrams.set_output_state(0, 0, 1, 0, 101, 0x20, 0),
        lambda: telegrams.set_output_state(0, 0, 1, 0, 0, 0x30, 0),
        lambda: telegrams.set_output_state(0, 0, 1, 0, 0, 0x20, -1),
        lambda: telegrams.get_output_state(0xFF),
        lambda: telegrams.reset_motor_position(-1, False),
        lambda: telegrams.message_write(10, "x"),
        lambda: telegrams.message_write(-1, "x"),
        lambda: telegrams.message_write(0, "x" * 59),
        lambda: telegrams.message_write(0, "café"),
        lambda: telegrams.message_write(0, "a\0b"),
        lambda: telegrams.message_read(20, 0, True),
        lambda: telegrams.message_read(0, 10, True),
        lambda: telegrams.start_program("sixteen_chars_xx.rxe"),
        lambda: telegrams.start_program("noextension"),
        lambda: telegrams.start_program("a.rxex"),
        lambda: telegrams.start_program(".rxe"),
        lambda: telegrams.start_program("a.b.c"),
        lambda: telegrams.start_program("bad\0.rxe"),
        lambda: telegrams.start_program("ü.rxe"),
        lambda: telegrams.open_read("*.rxe"),
        lambda: telegrams.open_write("a.rxe", -1),
        lambda: telegrams.play_tone(70000, 10),
        lambda: telegrams.read(0, 0),
        lambda: telegrams.write(0, b""),
        lambda: telegrams.close(256),
    ],
)
def test_out_of_range_parameters_are_refused(build: Callable[[], bytes]) -> None:
    """Each out-of-range parameter raises ParameterError, a ValueError."""
    with pytest.raises(ParameterError) as info:
        build()
    assert isinstance(info.value, ValueError)


def test_the_boundaries_are_accepted() -> None:
    """±100 power, port 0xFF for all, inbox 9, a 15.3 name and wildcards in a pattern."""
    assert telegrams.set_output_state(0xFF, -100, 7, 2, 100, 0x40, 0xFFFFFFFF)[2:4] == hexb("ff 9c")
    assert telegrams.set_output_state(2, 100, 0, 0, -100, 0, 0)[3] == 100
    assert telegrams.find_first("*.*")[2:5] == b"*.*"
    assert telegrams.open_read("fifteen_chars_x.abc")[2:21] == b"fifteen_chars_x.abc"
    assert telegrams.message_read(19, 9, False) == hexb("00 13 13 09 00")
