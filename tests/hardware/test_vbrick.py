"""The virtual brick answers the production driver over TCP exactly as an NXT (firmware 1.29)."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from hardware.control.references import Chirp, Pulse, Step
from hardware.control.spec import Limits, LtiController, RunSpec
from hardware.nxt import errors
from hardware.nxt.brick import Brick
from hardware.nxt.lcp import OutputMode, RegulationMode, RunState
from hardware.nxt.runner import protocol as rp
from hardware.nxt.runner import upload
from hardware.nxt.runner.protocol import Reason, State
from hardware.nxt.runner.replies import Status, parse_batch, parse_status
from hardware.sim.loop import simulate
from hardware.sim.plant import Fault, NxtPlant
from hardware.sim.vbrick import VirtualBrick
from hardware.sim.vbrick_runner import check_tables, tables_to_spec
from hardware.sim.vbrick_server import (
    BLUETOOTH,
    LatencyModel,
    LinkProfile,
    VirtualBrickServer,
    serve_forever,
    serve_tcp,
)
from hardware.transports.base import frame, open_transport
from tests.hardware.vbrick_helpers import RawLink, run_runner, upload_spec

SEED = 7
LAB1 = RunSpec(ts_ms=10, duration_s=10.0, reference=Pulse(20.0, 2.5, 5.0))
PI = LtiController(
    np.array([[1.0]]),
    np.array([[0.125, -0.125]]),
    np.array([[0.25]]),
    np.array([[0.5, -0.5]]),
    np.zeros((1, 1)),
    np.array([0.5]),
)
CHIRP = RunSpec(5, 6.0, Chirp(60.0, 0.1, 4.0, 5.0, delay_s=0.2505, offset=-3.0), PI)


def _no_vbrick_threads() -> bool:
    return not any(t.name.startswith("vbrick") for t in threading.enumerate())


@pytest.fixture
def vbrick() -> VirtualBrick:
    """A virtual brick on a manual clock with a seeded plant."""
    return VirtualBrick(NxtPlant.from_seed(SEED))


@pytest.fixture
def server(vbrick: VirtualBrick) -> Iterator[VirtualBrickServer]:
    """The brick served on a free local port; its threads are joined afterwards."""
    with VirtualBrickServer(vbrick) as served:
        yield served
    assert _no_vbrick_threads()


@pytest.fixture
def brick(server: VirtualBrickServer) -> Iterator[Brick]:
    """The production driver over ``tcp://``."""
    with open_transport(server.url) as transport:
        yield Brick(transport, timeout_s=10.0)


@pytest.fixture
def raw(server: VirtualBrickServer) -> Iterator[RawLink]:
    """A raw framed socket to the server."""
    link = RawLink(server.url)
    yield link
    link.close()


def _with_program(brick: Brick, name: str = "prog.rxe") -> None:
    brick.upload(name, bytes(64))
    brick.start_program(name)


# ---------------------------------------------------------------- exact bytes


@pytest.mark.parametrize(
    ("request_hex", "reply_hex"),
    [
        ("01 88", "02 88 00 7c 01 1d 01"),
        ("00 0d", "02 0d 00 c0 27 09 00"),
        ("00 0b", "02 0b 00 4c 1d"),
        ("00 01", "02 01 ec"),
        ("00 11", "02 11 ec" + " 00" * 20),
        ("00 13 0a 00 01", "02 13 ec" + " 00" * 61),
        ("00 06 00", "02 06 00 00 00 00 00 00 00 00 00 00 00" + " 00" * 12),
        ("00 30", "02 30 be"),
        ("01 06 00", "02 06 be"),
        ("01 97", "02 97 be"),
    ],
)
def test_replies_byte_for_byte(vbrick: VirtualBrick, request_hex: str, reply_hex: str) -> None:
    """Test vectors of nxt-hardware.md §5 and the firmware's refusals, byte for byte."""
    assert vbrick.handle(bytes.fromhex(request_hex)) == bytes.fromhex(reply_hex)


@pytest.mark.parametrize("telegram", ["80 0d", "81 88", "80 30", "02 0d 00", "37 01", "00"])
def test_no_reply_commands_and_garbage_get_no_reply(vbrick: VirtualBrick, telegram: str) -> None:
    """Types 0x80/0x81, replies, unknown types and a lone byte are never answered."""
    assert vbrick.handle(bytes.fromhex(telegram)) is None


def test_output_state_test_vector(vbrick: VirtualBrick) -> None:
    """SETOUTPUTSTATE A 75 ON|REG SPEED RUNNING reads back as in §5 (counters still 0)."""
    assert vbrick.handle(bytes.fromhex("80 04 00 4b 05 01 00 20 00 00 00 00")) is None
    expected = "02 06 00 00 4b 05 01 00 20 00 00 00 00" + " 00" * 12
    assert vbrick.handle(bytes.fromhex("00 06 00")) == bytes.fromhex(expected)


# ---------------------------------------------------------------- the driver over TCP


def test_identity_battery_and_keep_alive(brick: Brick, vbrick: VirtualBrick) -> None:
    """Firmware 1.29 / protocol 1.124, device info, battery from the plant, 10 min sleep."""
    version = brick.get_firmware_version()
    assert (version.protocol, version.firmware) == ("1.124", "1.29")
    info = brick.get_device_info()
    assert (info.name, info.bt_address) == ("NXT", "00:16:53:0A:0B:0C")
    assert info.free_flash_bytes == vbrick.fs.free_bytes
    assert brick.get_battery_level_mv() == 7500
    vbrick.set_battery_v(6.2)
    assert brick.get_battery_level_mv() == 6200
    assert brick.keep_alive() == 600_000


def test_output_state_round_trip_and_motion(brick: Brick, vbrick: VirtualBrick) -> None:
    """Settings read back; positive power turns the motor forward, negative back."""
    regulated = OutputMode.MOTORON | OutputMode.REGULATED
    brick.set_output_state(1, 75, regulated, RegulationMode.MOTOR_SPEED, 10, RunState.RUNNING, 360)
    state = brick.get_output_state(1)
    assert (state.port, state.power_pct, state.mode, state.regulation) == (1, 75, regulated, 1)
    assert (state.turn_ratio, state.run_state, state.tacho_limit_deg) == (10, RunState.RUNNING, 360)
    brick.set_output_state(0, 50, require_reply=True)
    vbrick.advance_ms(500)
    forward = brick.get_output_state(0)
    assert forward.tacho_count_deg > 100
    assert forward.tacho_count_deg == forward.rotation_count_deg == forward.block_tacho_count_deg
    assert brick.get_output_state(1).tacho_count_deg == 0  # no motor on B
    brick.set_output_state(0, -50, require_reply=True)
    vbrick.advance_ms(1000)
    assert brick.get_output_state(0).tacho_count_deg < forward.tacho_count_deg


def test_reset_motor_position(brick: Brick, vbrick: VirtualBrick) -> None:
    """Relative resets the block tacho count, absolute the rotation count."""
    brick.set_output_state(0, 40, require_reply=True)
    vbrick.advance_ms(300)
    brick.reset_motor_position(0, relative=True)
    moved = brick.get_output_state(0)
    assert moved.block_tacho_count_deg == 0 < moved.rotation_count_deg
    brick.reset_motor_position(0, relative=False)
    assert brick.get_output_state(0).rotation_count_deg == 0


def test_tacho_limit_stops_the_motor(brick: Brick, vbrick: VirtualBrick) -> None:
    """With a tacho limit the port goes idle once the count has travelled that far."""
    brick.set_output_state(0, 60, tacho_limit_deg=90, require_reply=True)
    vbrick.advance_ms(2000)
    state = brick.get_output_state(0)
    assert state.run_state == RunState.IDLE
    assert state.tacho_count_deg >= 90


def test_unplugged_and_stalled_motors_do_not_count(brick: Brick, vbrick: VirtualBrick) -> None:
    """Faults on demand: an unplugged encoder freezes, a stalled shaft does not turn."""
    for fault in (Fault.UNPLUGGED, Fault.STALL):
        vbrick.set_fault(fault)
        before = brick.get_output_state(0).tacho_count_deg
        brick.set_output_state(0, 80, require_reply=True)
        vbrick.advance_ms(500)
        assert brick.get_output_state(0).tacho_count_deg == before
        brick.set_output_state(0, 0, require_reply=True)
    vbrick.set_fault(Fault.NONE)


def test_mailboxes_refuse_without_a_program(brick: Brick) -> None:
    """0xEC for MESSAGEWRITE and MESSAGEREAD while no program runs."""
    with pytest.raises(errors.NoActiveProgramError):
        brick.message_write(0, "hello")
    with pytest.raises(errors.NoActiveProgramError):
        brick.message_read(10)


def test_mailbox_queues_are_five_deep_and_drop_the_oldest(
    brick: Brick, vbrick: VirtualBrick
) -> None:
    """Inboxes and outboxes hold 5 messages; a 6th and 7th push out the oldest."""
    _with_program(brick)
    for i in range(7):
        brick.message_write(3, f"in {i}")
        vbrick.mailboxes.put_text(12, f"out {i}")
    assert [brick.message_read(3) for _ in range(6)] == [f"in {i}" for i in range(2, 7)] + [None]
    assert brick.message_read(12, remove=False) == "out 2"
    assert [brick.message_read(12) for _ in range(5)] == [f"out {i}" for i in range(2, 7)]
    empty = vbrick.handle(bytes.fromhex("00 13 0c 04 01"))
    assert empty is not None
    assert empty[:5] == bytes.fromhex("02 13 40 04 00") and len(empty) == 64
    brick.message_write(0, "x" * 58)
    assert brick.message_read(0) == "x" * 58


def test_file_round_trip_and_status_codes(brick: Brick, vbrick: VirtualBrick) -> None:
    """Upload/download in chunks; 0x87 missing, 0x8F exists, 0x82 full, searches end in 0x87."""
    data = bytes(range(256)) * 3
    brick.upload("data.bin", data)
    assert brick.download("data.bin") == data
    brick.upload("data.bin", b"replaced")  # upload deletes first
    assert brick.download("data.bin") == b"replaced"
    with pytest.raises(errors.BrickFileExistsError):
        brick.open_write("data.bin", 10)
    for missing in (brick.open_read, brick.delete, brick.start_program):
        with pytest.raises(errors.BrickFileNotFoundError):
            missing("missing.rxe")
    with pytest.raises(errors.NoSpaceError):
        brick.open_write("huge.bin", vbrick.fs.free_bytes + 1)
    brick.upload("prog.rxe", b"p")
    first = brick.find_first("*.rxe")
    assert (first.name, first.size_bytes) == ("prog.rxe", 1)
    with pytest.raises(errors.BrickFileNotFoundError):
        brick.find_next(first.handle)
    brick.close(first.handle)
    every = brick.find_first("*.*")
    assert brick.find_next(every.handle).name == "prog.rxe"
    brick.close(every.handle)
    assert every.name == "data.bin"
    with pytest.raises(errors.BrickFileNotFoundError):
        brick.find_first("*.log")


def test_program_start_and_stop_reset_the_motors(brick: Brick, vbrick: VirtualBrick) -> None:
    """STARTPROGRAM/STOPPROGRAM idle every port and zero the counters; 0xEC when none runs."""
    brick.upload("prog.rxe", bytes(8))
    switches: list[Callable[[], None]] = [lambda: brick.start_program("prog.rxe")]
    for switch in [*switches, brick.stop_program]:
        brick.set_output_state(0, 70, require_reply=True)
        vbrick.advance_ms(400)
        assert brick.get_output_state(0).tacho_count_deg > 0
        switch()
        state = brick.get_output_state(0)
        assert (state.power_pct, state.mode, state.run_state) == (0, 0, RunState.IDLE)
        assert (state.tacho_count_deg, state.rotation_count_deg) == (0, 0)
        vbrick.advance_ms(400)
        assert brick.get_output_state(0).tacho_count_deg == 0
    with pytest.raises(errors.NoActiveProgramError):
        brick.stop_program()
    with pytest.raises(errors.NoActiveProgramError):
        brick.get_current_program_name()
    brick.start_program("prog.rxe")
    assert brick.get_current_program_name() == "prog.rxe"


def test_no_reply_commands_are_not_answered_over_tcp(raw: RawLink) -> None:
    """A no-reply KEEPALIVE gets nothing: the next frame is the reply to the next request."""
    raw.send(frame(bytes.fromhex("80 0d")) + frame(bytes.fromhex("81 88")))
    assert raw.request(bytes.fromhex("00 0b"))[:3] == bytes.fromhex("02 0b 00")


def test_garbage_and_disconnects_do_not_crash_the_server(server: VirtualBrickServer) -> None:
    """Impossible lengths, junk telegrams and a half frame, then a fresh client is served."""
    junk = RawLink(server.url)
    try:
        junk.send(b"\xff\xff garbage \x00\x00" + frame(b"\x37") + frame(b"\x00\x6f\x01"))
        assert junk.resync(bytes.fromhex("00 0d")) == bytes.fromhex("02 0d 00 c0 27 09 00")
        junk.send(b"\x05\x00\x00")  # half a frame, then gone
    finally:
        junk.close()
    with open_transport(server.url) as transport:
        assert Brick(transport).keep_alive() == 600_000


def test_one_client_at_a_time(server: VirtualBrickServer, raw: RawLink) -> None:
    """A second connection is closed at once while the first is served."""
    assert raw.request(bytes.fromhex("00 0d"))[2] == 0
    second = RawLink(server.url)
    assert second.closed_by_peer()
    second.close()
    assert raw.request(bytes.fromhex("00 0d"))[2] == 0


def test_connection_dropped_after_n_telegrams(server: VirtualBrickServer) -> None:
    """Fault injection: the link drops after the armed count; reconnecting works."""
    server.drop_connection_after(2)
    with open_transport(server.url) as transport:
        driver = Brick(transport)
        driver.keep_alive()
        driver.keep_alive()
        with pytest.raises(errors.TransportError):
            driver.keep_alive()
    with open_transport(server.url) as transport:
        assert Brick(transport).keep_alive() == 600_000


def test_the_brick_falls_asleep_without_keep_alive(
    server: VirtualBrickServer, vbrick: VirtualBrick
) -> None:
    """KEEPALIVE postpones the sleep limit; 10 min without one and the link goes dead."""
    with open_transport(server.url) as transport:
        driver = Brick(transport)
        vbrick.advance_ms(599_000)
        driver.keep_alive()
        vbrick.advance_ms(599_000)
        assert driver.get_battery_level_mv() > 0
        vbrick.advance_ms(1_000)
        assert vbrick.asleep
        with pytest.raises(errors.TransportError):
            driver.get_battery_level_mv()
    vbrick.wake()
    with open_transport(server.url) as transport:
        assert Brick(transport).keep_alive() == 600_000


def test_latency_is_heavy_tailed_and_repeatable() -> None:
    """Lognormal around 30 ms with rare 0.5–3 s stalls, the same for the same seed."""
    model, again = LatencyModel(BLUETOOTH), LatencyModel(BLUETOOTH)
    delays = [model.next_delay_s() for _ in range(2000)]
    assert delays == [again.next_delay_s() for _ in range(2000)]
    assert 0.025 < float(np.median(delays)) < 0.035
    assert 5 <= sum(d >= 0.5 for d in delays) <= 40
    assert max(delays) < 3.5
    assert LatencyModel(LinkProfile()).next_delay_s() == 0.0


def test_realtime_clock_moves_the_motor() -> None:
    """serve_tcp with the real-time clock: the plant turns without anyone advancing time."""
    with serve_tcp(port=0, seed=SEED) as served, open_transport(served.url) as transport:
        driver = Brick(transport)
        driver.set_output_state(0, 60)
        deadline = time.monotonic() + 30.0
        while driver.get_output_state(0).tacho_count_deg < 50:
            assert time.monotonic() < deadline, "the motor never turned"
            time.sleep(0.01)
    assert _no_vbrick_threads()


def test_a_closed_client_frees_the_brick(server: VirtualBrickServer) -> None:
    """Closing the only client frees the brick for the next one."""
    first = socket.create_connection(server.address, timeout=10.0)
    first.close()
    with open_transport(server.url) as transport:
        assert Brick(transport).get_firmware_version().firmware == "1.29"


# ---------------------------------------------------------------- the runner


def test_runner_open_loop_pulse_equals_simulate(brick: Brick, vbrick: VirtualBrick) -> None:
    """Lab 1 through the runner protocol: the downloaded log is simulate() on the same plant."""
    session = run_runner(brick, vbrick, LAB1)
    assert session.statuses[:2] == [
        Status(1, State.IDLE, Reason.NONE, 0, 0),
        Status(1, State.RUNNING, Reason.NONE, 0, 0),
    ]
    assert session.statuses[-1] == Status(1, State.DONE, Reason.COMPLETED, 1000, 0)
    expected = simulate(LAB1, NxtPlant.from_seed(SEED))
    assert session.log.reason == Reason.COMPLETED
    assert_array_equal(session.log.columns(), expected.columns)
    assert_array_equal(session.log.late_ms, np.zeros(1000))
    assert brick.get_output_state(0).power_pct == 0
    y, u = session.log.y_deg, session.log.u
    for text in session.live:
        batch = parse_batch(text)
        span = slice(batch.first_index, batch.first_index + len(batch.u))
        assert_array_equal(batch.y_deg, y[span])
        assert_array_equal(batch.u, u[span])
    assert session.live


def test_runner_watchdog_stops_a_run_without_heartbeat(brick: Brick, vbrick: VirtualBrick) -> None:
    """No H for more than the bound: reason 4, the motor off, the log ends there."""
    spec = RunSpec(ts_ms=10, duration_s=5.0, reference=Step(30.0))
    session = run_runner(brick, vbrick, spec, heartbeat=False)
    final = session.statuses[-1]
    assert (final.state, final.reason) == (State.DONE, Reason.WATCHDOG)
    assert final.samples == len(session.log.u) == 201  # t = 0 … 2000 ms
    assert session.log.reason == Reason.WATCHDOG
    assert brick.get_output_state(0).power_pct == 0


def test_runner_refuses_an_incomplete_upload_and_answers_query(brick: Brick) -> None:
    """G before every set is acknowledged gives ``V1:0 6``; Q asks for the status; X ends it."""
    brick.upload(rp.RUNNER_FILENAME, b"r")
    brick.start_program(rp.RUNNER_FILENAME)
    assert brick.message_read(rp.STATUS_OUTBOX) == "V1:0 0 0 0"
    n_sets = upload_spec(brick, LAB1)
    brick.message_write(rp.PARAM_INBOX, upload.go_message(n_sets + 1))
    assert brick.message_read(rp.STATUS_OUTBOX) == "V1:0 6 0 0"
    brick.message_write(rp.PARAM_INBOX, "i0:1 2")
    brick.message_write(rp.PARAM_INBOX, "S0:2 1")
    reply = brick.message_read(rp.STATUS_OUTBOX)
    assert reply is not None and reply.startswith("N0:1 ")
    brick.message_write(rp.CONTROL_INBOX, rp.QUERY)
    status = brick.message_read(rp.STATUS_OUTBOX)
    assert status is not None and parse_status(status).state == State.IDLE
    brick.message_write(rp.CONTROL_INBOX, rp.ABORT)
    with pytest.raises(errors.NoActiveProgramError):
        brick.get_current_program_name()


def test_runner_abort_and_stop_program_mid_run(brick: Brick, vbrick: VirtualBrick) -> None:
    """X during a run ends it with reason 5 at the next sample; the log is complete."""
    brick.upload(rp.RUNNER_FILENAME, b"r")
    brick.start_program(rp.RUNNER_FILENAME)
    brick.message_read(rp.STATUS_OUTBOX)
    brick.message_write(rp.PARAM_INBOX, upload.go_message(upload_spec(brick, LAB1)))
    assert brick.message_read(rp.STATUS_OUTBOX) == "V1:1 0 0 0"
    vbrick.advance_ms(95)
    brick.message_write(rp.CONTROL_INBOX, rp.ABORT)
    vbrick.advance_ms(10)
    assert brick.message_read(rp.STATUS_OUTBOX) == "V1:2 5 10 0"
    assert brick.get_output_state(0).power_pct == 0


@pytest.mark.parametrize(
    "spec",
    [
        LAB1,
        RunSpec(10, 20.0, Pulse(20.0, 2.5, 5.0, amplitude2=8.0)),
        RunSpec(3, 3.6, Pulse(-35.0, 0.7, 1.3, 0.25, 3.0, amplitude2=12.5), PI, Limits(40, 720.0)),
        RunSpec(10, 3.0, Step(90.0, 0.5), PI),
        CHIRP,
        RunSpec(10, 22.0, Chirp(30.0, 0.1, 5.0, 20.0, 1.0, 2.5)),
        RunSpec(1, 2.0, Chirp(-8.0, 40.0, 0.000001, 1.5)),
        RunSpec(1000, 600.0, Chirp(25.0, 0.0, 0.45, 3000.0, 12.345678)),
    ],
    ids=["lab1", "pulse2", "pulse2-pi", "step-pi", "chirp-pi", "chirp", "falling", "slow"],
)
def test_runner_tables_decode_to_the_spec(spec: RunSpec) -> None:
    """The emulation rebuilds exactly the spec the PC encoded (float32 levels, timing in whole
    µs, chirp sweeps in whole ms and frequencies in whole µHz), so its runs are simulate()'s."""
    tables = upload.spec_tables(spec)
    ints = [*tables.ints, *[0] * (rp.N_INT - len(tables.ints))]
    n_sets = len(upload.encode_tables(tables))
    assert check_tables(ints, n_sets, [True] * n_sets)
    assert tables_to_spec(ints, list(tables.floats)).to_dict() == spec.to_dict()


def test_runner_refuses_chirp_tables_no_spec_can_hold() -> None:
    """A chirp without a sweep or an f1, or with a phase part out of range, is refused."""
    ints = list(upload.spec_tables(CHIRP).ints)
    assert check_tables(ints, 1, [True])
    for slot, bad in [(rp.I_P3, 0), (rp.I_F1, 0), (rp.I_F0, -1), (rp.I_P1, 1000)]:
        assert not check_tables([*ints[:slot], bad, *ints[slot + 1 :]], 1, [True]), slot
    for slot in range(rp.I_PH, rp.N_INT):
        assert not check_tables([*ints[:slot], rp.PHASE_UNITS, *ints[slot + 1 :]], 1, [True])


def test_runner_chirp_in_closed_loop_equals_simulate(brick: Brick, vbrick: VirtualBrick) -> None:
    """A chirp through the runner protocol: the log is simulate() on the same plant, r in
    float32 as the log file holds it."""
    session = run_runner(brick, vbrick, CHIRP)
    assert session.statuses[-1] == Status(1, State.DONE, Reason.COMPLETED, 1200, 0)
    expected = simulate(CHIRP, NxtPlant.from_seed(SEED)).columns
    columns = session.log.columns()
    assert_array_equal(columns[[0, 2, 3]], expected[[0, 2, 3]])
    assert_array_equal(columns[1], expected[1].astype(np.float32))
    assert np.ptp(columns[2]) > 60  # it did move


def test_serve_forever_returns_when_stopped() -> None:
    """The CLI entry point serves until its stop event is set, then joins its threads."""
    stop = threading.Event()
    worker = threading.Thread(target=serve_forever, kwargs={"port": 0, "stop": stop})
    worker.start()
    stop.set()
    worker.join()
    assert _no_vbrick_threads()
