"""The on-brick runner: it compiles, and its protocol round-trips every spec the runtime accepts.

There is no NXT VM here, so :class:`BrickMirror` re-implements the NXC program's message parsing,
checksum, reference generator and control step in Python, statement for statement, with float32
arithmetic (one rounding per operation, as the NXT firmware's float opcodes do). Keep it in step
with ``hardware/nxt/runner/runner.nxc``.
"""

from __future__ import annotations

import math
import os
import random
import re
import shutil
import struct
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from hardware.control.references import Chirp, Pulse, Ramp, Reference, Sine, Step
from hardware.control.runtime import ControllerRuntime
from hardware.control.spec import Limits, LtiController, RunSpec, spec_from_dict
from hardware.nxt.runner import build, replies
from hardware.nxt.runner import protocol as p
from hardware.nxt.runner import upload as up

F32 = np.float32
NXC = build.SOURCE_PATH.read_text()


# ---------------------------------------------------------------- the NXC program, in Python


class BrickMirror:
    """runner.nxc's parameter reception and control loop (functions named as in the NXC)."""

    def __init__(self) -> None:
        self.iv = [0] * p.N_INT
        self.fv = [F32(0.0)] * p.N_FLT
        self.set_ok = [0] * 31
        self.s1 = self.s2 = self.count = self.bad = 0
        self.pos = self.perr = 0
        self.replies: list[str] = []

    # parsing ----------------------------------------------------------------
    def checksum_add(self, msg: str) -> None:
        for c in msg.encode("ascii"):
            self.s1 = (self.s1 + c) % 255
            self.s2 = (self.s2 + self.s1) % 255
        self.s1 = (self.s1 + 10) % 255
        self.s2 = (self.s2 + self.s1) % 255

    def parse_uint(self, msg: str) -> int:
        v = nd = 0
        while self.pos < len(msg):
            c = ord(msg[self.pos])
            if c < 48 or c > 57:
                break
            c -= 48
            if v > 214748364 or (v == 214748364 and c > 7):
                self.perr = 1
            if self.perr == 0:
                v = v * 10 + c
            nd += 1
            self.pos += 1
        if nd == 0:
            self.perr = 1
        return v

    def parse_int(self, msg: str) -> int:
        neg = 0
        if self.pos < len(msg) and msg[self.pos] == "-":
            neg = 1
            self.pos += 1
        v = self.parse_uint(msg)
        return -v if neg else v

    def parse_float(self, msg: str) -> np.float32:
        m = self.parse_int(msg)
        e = 0
        if m >= 16777216 or m <= -16777216:
            self.perr = 1
        if self.pos < len(msg) and msg[self.pos] == "p":
            self.pos += 1
            e = self.parse_int(msg)
            if e > 127 or e < -149:
                self.perr = 1
        f = F32(m)
        if self.perr:
            return F32(0.0)
        for _ in range(e):
            f = f * F32(2.0)
        for _ in range(-e):
            f = f * F32(0.5)
        return f

    def handle_write(self, msg: str) -> None:
        table = msg[0]
        if table in "if":
            self.s1 = self.s2 = self.count = self.bad = 0
            table = table.upper()
        self.pos = 1
        self.perr = 0
        off = self.parse_uint(msg)
        if self.pos >= len(msg) or msg[self.pos] != ":":
            self.perr = 1
        self.pos += 1
        while self.perr == 0:
            if table == "I":
                if off >= p.N_INT:
                    self.perr = 1
                    break
                self.iv[off] = self.parse_int(msg)
            else:
                if off >= p.N_FLT:
                    self.perr = 1
                    break
                self.fv[off] = self.parse_float(msg)
            off += 1
            if self.pos >= len(msg):
                break
            if msg[self.pos] != " ":
                self.perr = 1
                break
            self.pos += 1
        if self.perr:
            self.bad = 1
        self.checksum_add(msg)
        self.count += 1

    def handle_set_end(self, msg: str) -> None:
        self.pos = 1
        self.perr = 0
        g = self.parse_uint(msg)
        if self.pos >= len(msg) or msg[self.pos] != ":":
            self.perr = 1
        self.pos += 1
        cnt = self.parse_uint(msg)
        if self.pos >= len(msg) or msg[self.pos] != " ":
            self.perr = 1
        self.pos += 1
        total = self.parse_uint(msg)
        if self.pos != len(msg) or g > 30:
            self.perr = 1
        mine = self.s2 * 256 + self.s1
        if self.perr == 0:
            if self.bad == 0 and cnt == self.count and total == mine:
                self.set_ok[g] = 1
                self.replies.append(f"A{g}:{mine}")
            else:
                self.set_ok[g] = 0
                self.replies.append(f"N{g}:{self.count} {mine}")
        self.s1 = self.s2 = self.count = self.bad = 0

    def out_of(self, slot: int, lo: int, hi: int) -> int:
        return 1 if self.iv[slot] < lo or self.iv[slot] > hi else 0

    def check_spec(self, nsets: int) -> int:
        if nsets < 1 or nsets > 31:
            return p.Reason.BAD_SPEC
        bad = sum(1 - self.set_ok[g] for g in range(nsets))
        bad += self.out_of(p.I_TS, 1, 1000) + self.out_of(p.I_N, 1, p.MAX_SAMPLES)
        bad += self.out_of(p.I_UMAX, 1, 100) + self.out_of(p.I_MAXANG, 0, 2147483647)
        bad += self.out_of(p.I_ORDER, 0, 8) + self.out_of(p.I_HB, 100, 60000)
        bad += self.out_of(p.I_PORT, 0, 2) + self.out_of(p.I_KIND, 0, 5)
        kind = self.iv[p.I_KIND]
        if kind in (1, 5):
            bad += self.out_of(p.I_P1, 0, 999) + self.out_of(p.I_P3, 1, 2147483647)
        if kind == 3:
            bad += self.out_of(p.I_P1, 0, 1073741823) + self.out_of(p.I_P2, 0, 1073741823)
            bad += self.out_of(p.I_P3, 0, 1073741823)
        if kind == 4:
            bad += self.out_of(p.I_P1, 0, 999) + self.out_of(p.I_P3, 1, 2147483647)
            bad += self.out_of(p.I_F0, 0, 2147483647) + self.out_of(p.I_F1, 1, 2147483647)
            for slot in range(p.I_PH, p.I_DDPH + 2):
                bad += self.out_of(slot, 0, 1073741823)
        return p.Reason.BAD_SPEC if bad else p.Reason.NONE

    def receive(self, msg: str) -> int | None:
        """One message from the parameter inbox (state IDLE); returns check_spec for G."""
        c = msg[0]
        if c in "IFif":
            self.handle_write(msg)
        if c == "S":
            self.handle_set_end(msg)
        if c == "G":
            self.pos = 1
            self.perr = 0
            nsets = self.parse_uint(msg)
            res = self.check_spec(nsets)
            return p.Reason.BAD_SPEC if self.perr else res
        return None

    # run ---------------------------------------------------------------------
    def start(self) -> None:
        """run_experiment's initialisation."""
        n = self.iv[p.I_ORDER]
        self.x = [F32(0.0)] * 8
        for i in range(n):
            self.x[i] = self.fv[5 + n * (n + 4) + i]
        iv = self.iv
        self.ph, self.ph_lo, self.dph, self.dph_lo, self.ddph, self.ddph_lo = -1, 0, 0, 0, 0, 0
        self.podd = 0
        if iv[p.I_KIND] == 3:
            self.ph, self.dph, self.dph_lo = iv[p.I_P1], iv[p.I_P2], iv[p.I_P3]
        if iv[p.I_KIND] == 4:
            self.ph, self.ph_lo = iv[p.I_PH], iv[p.I_PH_LO]
            self.dph, self.dph_lo = iv[p.I_DPH], iv[p.I_DPH_LO]
            self.ddph, self.ddph_lo = iv[p.I_DDPH], iv[p.I_DDPH_LO]
        self.reason = p.Reason.NONE

    @staticmethod
    def sine_of_phase(q: int) -> np.float32:
        if q >= 536870912:
            q -= 1073741824
        if q > 268435456:
            q = 536870912 - q
        if q < -268435456:
            q = -536870912 - q
        z = F32(q)
        z = z / F32(268435456.0)
        z2 = z * z
        pp = F32(-0.0000035988433)
        for coef in ("0.00016044118", "-0.004681754", "0.079692625", "-0.6459641", "1.5707964"):
            pp = pp * z2
            pp = pp + F32(coef)
        return pp * z

    def advance_phase(self) -> None:
        units = 1073741824
        self.ph_lo = self.ph_lo + self.dph_lo
        self.ph = self.ph + self.dph
        if self.ph_lo >= units:
            self.ph_lo -= units
            self.ph += 1
        if self.ph >= units:
            self.ph -= units
        self.dph_lo = self.dph_lo + self.ddph_lo
        self.dph = self.dph + self.ddph
        if self.dph_lo >= units:
            self.dph_lo -= units
            self.dph += 1
        if self.dph >= units:
            self.dph -= units
        assert max(self.ph, self.ph_lo, self.dph, self.dph_lo) < units  # no 32-bit overflow

    def reference(self, t_ms: int) -> np.float32:
        iv, fv = self.iv, self.fv
        kind = iv[p.I_KIND]
        if kind == 4 and (t_ms < iv[p.I_DMS] or t_ms >= iv[p.I_P2]):
            return fv[0]
        if kind in (3, 4):
            r = self.sine_of_phase(self.ph)
            r = r * fv[1]
            r = r + fv[0]
            self.advance_phase()
            return r
        if t_ms < iv[p.I_DMS]:
            return fv[0]
        if kind == 0:
            return fv[1]
        if kind == 2:
            e = F32(t_ms - iv[p.I_DMS])
            return e * fv[2] + fv[1]
        if self.ph < 0:
            self.ph = (t_ms - iv[p.I_DMS]) * 1000 + iv[p.I_P1]
        else:
            self.ph = self.ph + iv[p.I_TS] * 1000
        assert 0 <= self.ph <= p.MAX_INT
        n = self.ph // iv[p.I_P3]
        self.podd = (self.podd + n) % 2
        self.ph = self.ph % iv[p.I_P3]
        if self.ph >= iv[p.I_P2]:
            return fv[0]
        return fv[2] if kind == 5 and self.podd == 1 else fv[1]

    def control(self, r: np.float32, y: int) -> int:
        iv, fv, x = self.iv, self.fv, self.x
        n = iv[p.I_ORDER]
        if y > iv[p.I_MAXANG] or y < -iv[p.I_MAXANG]:
            self.reason = p.Reason.MAX_ANGLE
            return 0
        yf = F32(y)
        acc = fv[3] * r
        acc = acc + fv[4] * yf
        for i in range(n):
            acc = acc + fv[5 + i] * x[i]
        huge = F32(1e30)
        with np.errstate(invalid="ignore", over="ignore"):
            t = acc - acc
        if not (acc < huge and acc > -huge and t == 0):
            self.reason = p.Reason.NONFINITE
            return 0
        umax = F32(iv[p.I_UMAX])
        acc = min(max(acc, -umax), umax)
        a, neg = (-acc, 1) if acc < 0 else (acc, 0)
        w = math.floor(a)  # the NXC fixes the conversion to floor(a) exactly
        if a - F32(w) >= F32(0.5):
            w += 1
        w = -w if neg else w
        uf = F32(w)
        a_off = 5 + n
        b_off = a_off + n * n
        e_off = b_off + 2 * n
        xn = []
        with np.errstate(over="ignore", invalid="ignore"):
            for i in range(n):
                acc = F32(0.0)
                for j in range(n):
                    acc = acc + fv[a_off + i * n + j] * x[j]
                acc = acc + fv[b_off + 2 * i] * r
                acc = acc + fv[b_off + 2 * i + 1] * yf
                acc = acc + fv[e_off + i] * uf
                xn.append(acc)
        self.x[:n] = xn
        return w


def upload(mirror: BrickMirror, messages: list[str]) -> int | None:
    """Feed an upload to the mirror; returns the go message's check result."""
    result = None
    for message in messages:
        result = mirror.receive(message)
    return result


# ---------------------------------------------------------------- specs


def paper_pulse() -> RunSpec:
    """Lab 1: open loop, pulse of 20 for 2.5 s every 5 s, Ts 10 ms."""
    return RunSpec(ts_ms=10, duration_s=10.0, reference=Pulse(20, 2.5, 5.0))


def pid_like() -> RunSpec:
    """Lab 2: PID on e = r − y, states [∫e, previous e], Ts 10 ms."""
    ts, kp, ki, kd = 0.01, 0.9, 0.4, 0.03
    ctl = LtiController(
        A=np.array([[1.0, 0.0], [0.0, 0.0]]),
        B=np.array([[ts, -ts], [1.0, -1.0]]),
        C=np.array([[ki, -kd / ts]]),
        D=np.array([[kp + kd / ts, -(kp + kd / ts)]]),
        E=np.zeros((2, 1)),
        x0=np.zeros(2),
    )
    return RunSpec(ts_ms=10, duration_s=4.0, reference=Step(90, delay_s=0.5), controller=ctl)


def state_feedback_estimator() -> RunSpec:
    """Lab 3: order-3 motor model, state feedback with a prediction estimator."""
    k, wn, ts = 8.34, 40.0, 0.01
    a_c = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -(wn**2), -2 * wn]])
    b_c = np.array([[0.0], [0.0], [k * wn**2]])
    h = np.array([[1.0, 0.0, 0.0]])
    phi, gamma, *_ = signal.cont2discrete((a_c, b_c, h, np.zeros((1, 1))), ts)
    gain = signal.place_poles(phi, gamma, [0.9, 0.85, 0.8]).gain_matrix
    ell = signal.place_poles(phi.T, h.T, [0.5, 0.45, 0.4]).gain_matrix.T
    kp = 0.05
    ctl = LtiController(
        A=phi - ell @ h,
        B=np.hstack([np.zeros((3, 1)), ell]),
        C=-gain,
        D=np.array([[kp, -kp]]),
        E=gamma,
        x0=np.zeros(3),
    )
    ref = Sine(amplitude=45, freq_hz=0.5, phase_rad=0.3)
    return RunSpec(ts_ms=10, duration_s=4.0, reference=ref, controller=ctl)


def two_height_pulse() -> RunSpec:
    """Lab 1 dead zone and gain: open loop, pulses of 20 and 8 alternating, Ts 10 ms."""
    return RunSpec(10, 20.0, Pulse(20, 2.5, 5.0, amplitude2=8))


def identification_chirp() -> RunSpec:
    """Lab 1 frequency response: open loop, 30 · chirp 0.1 → 5 Hz over 20 s after 1 s, Ts 5 ms."""
    return RunSpec(5, 22.0, Chirp(30, 0.1, 5.0, 20.0, delay_s=1.0, offset=2.5))


OLD_KINDS = ("step", "pulse", "ramp", "sine")


def random_spec(rng: random.Random, kinds: tuple[str, ...] = OLD_KINDS) -> RunSpec:
    """A spec the runtime accepts, over the reference ``kinds`` and orders 0..8 ("pulse2": a
    pulse with two heights; the draws for the other kinds are those before it existed)."""
    ts = rng.choice([1, 2, 4, 5, 10, 20, 50, 100, 1000])
    duration = round(rng.uniform(ts / 1000, min(200.0, ts * p.MAX_SAMPLES / 1000)), 3)
    if round(duration * 1000 / ts) < 1:
        duration = ts / 1000
    kind = rng.choice(kinds)
    mag = 10 ** rng.uniform(-3, 3)
    ref: dict[str, object] = {"kind": kind, "offset": rng.uniform(-mag, mag)}
    if kind in ("step", "pulse", "sine", "pulse2", "chirp"):
        ref["amplitude"] = rng.uniform(-mag, mag)
    if kind in ("step", "pulse", "ramp", "pulse2", "chirp"):
        ref["delay_s"] = rng.choice([0.0, rng.randrange(0, 5000) / 1000, rng.uniform(0, 5)])
    if kind == "pulse":
        period = rng.choice([rng.randrange(1, 10000) / 1000, rng.uniform(0.001, 20), 2000.0])
        ref["period_s"] = period
        ref["width_s"] = rng.choice([period, period / 2, rng.uniform(0, period)]) or period
    if kind == "ramp":
        ref["slope_per_s"] = rng.uniform(-mag, mag)
    if kind == "sine":
        ref["freq_hz"] = 10 ** rng.uniform(-2, 2)
        ref["phase_rad"] = rng.uniform(-10, 10)
    if kind == "pulse2":
        # Whole µs: the runner's period then does not drift from the runtime's (PROTOCOL.md).
        period = rng.choice([rng.randrange(1, 10000) / 1000, rng.randrange(1, 20_000_000) / 1e6])
        width = rng.choice([period, period / 2, rng.uniform(0, period)]) or period
        ref.update(kind="pulse", period_s=period, width_s=width)
        ref["amplitude2"] = rng.uniform(-mag, mag)
    if kind == "chirp":
        ref["f0_hz"] = rng.choice([0.0, 10 ** rng.uniform(-2, 1.5)])
        ref["f1_hz"] = 10 ** rng.uniform(-2, 2)
        ref["sweep_s"] = rng.choice([rng.randrange(1, 100_000) / 1000, rng.uniform(0.001, 200)])
    n = rng.randrange(0, 9)

    def matrix(rows: int, cols: int, scale: float) -> list[list[float]]:
        return [[rng.gauss(0, scale) for _ in range(cols)] for _ in range(rows)]

    a = np.array(matrix(n, n, 1.0)).reshape(n, n)
    if n:
        a *= rng.uniform(0.1, 0.95) / max(1e-9, max(abs(np.linalg.eigvals(a))))
    controller = {
        "A": a.tolist(),
        "B": matrix(n, 2, 10 ** rng.uniform(-4, 1)),
        "C": matrix(1, n, 10 ** rng.uniform(-2, 2)),
        "D": matrix(1, 2, 10 ** rng.uniform(-2, 1)),
        "E": matrix(n, 1, 10 ** rng.uniform(-4, 0)),
        "x0": [rng.uniform(-1, 1) for _ in range(n)],
    }
    limits = {"u_max": rng.randrange(1, 101), "max_angle_deg": rng.uniform(1, 1e6)}
    data = {"ts_ms": ts, "duration_s": duration, "reference": ref}
    return spec_from_dict({**data, "controller": controller, "limits": limits})


NAMED = {
    "paper_pulse": paper_pulse,
    "pid_like": pid_like,
    "state_feedback_estimator": state_feedback_estimator,
    "two_height_pulse": two_height_pulse,
    "identification_chirp": identification_chirp,
}


def all_specs() -> list[RunSpec]:
    """The named specs, 300 random ones of the first four kinds, 150 of the two newer ones."""
    rng, newer = random.Random(20240611), random.Random(20250101)
    specs = [f() for f in NAMED.values()] + [random_spec(rng) for _ in range(300)]
    return specs + [random_spec(newer, ("pulse2", "chirp")) for _ in range(150)]


def spec_floats(spec: RunSpec) -> list[float]:
    """The controller's numbers in the runner's float-table order (after the 3 reference ones)."""
    c = spec.controller
    parts = [c.D[0], c.C[0], c.A.reshape(-1), c.B.reshape(-1), c.E[:, 0], c.x0]
    return [float(v) for part in parts for v in part]


# ---------------------------------------------------------------- compile


def test_the_runner_compiles_with_nbc(tmp_path: Path) -> None:
    """runner.nxc compiles for the standard firmware to a small .rxe (skipped without nbc,
    except in CI, where a missing compiler is a failure)."""
    if shutil.which("nbc") is None:
        if os.environ.get("CI"):
            pytest.fail("nbc is not installed in CI (apt-get install nbc)")
        pytest.skip("nbc is not installed")
    rxe = build.build_runner(tmp_path)
    assert rxe.name == p.RUNNER_FILENAME
    assert len(rxe.name) <= 19
    data = rxe.read_bytes()
    assert data.startswith(b"MindstormsNXT")
    assert 1000 < len(data) < 16_000


def test_a_missing_compiler_is_a_clear_error(tmp_path: Path) -> None:
    """build_runner names the missing compiler and the package to install."""
    with pytest.raises(build.RunnerBuildError, match="apt-get install nbc"):
        build.build_runner(tmp_path, nbc=str(tmp_path / "no-such-nbc"))


def test_the_nxc_constants_match_the_python_side() -> None:
    """Version, table sizes, sample limit, file name and reason codes agree with runner.nxc."""

    def define(name: str) -> str:
        match = re.search(rf"^#define {name} (\S+)", NXC, re.MULTILINE)
        assert match, name
        return match.group(1)

    assert int(define("RUNNER_VERSION")) == p.RUNNER_VERSION
    assert int(define("N_INT")) == p.N_INT
    assert int(define("N_FLT")) == p.N_FLT == 5 + 8 * 8 + 5 * 8
    assert int(define("MAX_SAMPLES")) == p.MAX_SAMPLES
    assert int(define("LOG_MARK")) == p.LOG_MARK
    assert define("LOG_NAME") == f'"{p.LOG_FILENAME}"'
    assert int(define("IN_PARAM")) == p.PARAM_INBOX
    assert int(define("IN_CTRL")) == p.CONTROL_INBOX
    assert int(define("OUT_STATUS")) + 10 == p.STATUS_OUTBOX
    assert int(define("OUT_LIVE")) + 10 == p.LIVE_OUTBOX
    names = ["COMPLETED", "ANGLE", "NONFINITE", "WATCHDOG", "ABORT", "BADSPEC", "LOGFILE"]
    assert [int(define(f"RS_{name}")) for name in names] == list(range(1, 8))
    assert len(p.Reason) == 8
    kinds = {name: int(define(f"K_{name.upper()}")) for name in p.KIND_CODES}
    assert kinds == p.KIND_CODES and int(define("K_PULSE2")) == p.KIND_PULSE2
    slots = {"F0": p.I_F0, "F1": p.I_F1, "PH": p.I_PH, "DPH": p.I_DPH, "DDPH": p.I_DDPH}
    assert {name: int(define(f"I_{name}")) for name in slots} == slots
    assert (p.I_PH_LO, p.I_DPH_LO, p.I_DDPH_LO) == (p.I_PH + 1, p.I_DPH + 1, p.I_DDPH + 1)
    assert int(define("PHASE_UNITS")) == p.PHASE_UNITS


def test_the_tables_of_the_first_four_kinds_are_unchanged() -> None:
    """The chirp and the two-height pulse came without a version change: a classic upload is
    the same, message for message, as before them (PROTOCOL.md's example)."""
    assert up.encode_spec(paper_pulse()) == [
        "i0:10 1000 100 100000 0 2000 0 1 0 0 2500000 5000000",
        "F0:0 5p2 0 1 0",
        "S0:2 46414",
        "G1",
    ]
    ints = up.spec_tables(RunSpec(10, 2.0, Sine(3.0, 0.5, 0.25))).ints
    assert ints == (10, 200, 100, 100000, 0, 2000, 0, 3, 0, 42722830, 5368709, 128849019)


# ---------------------------------------------------------------- round trip


@pytest.mark.parametrize("spec", all_specs()[: len(NAMED)], ids=list(NAMED))
def test_named_specs_round_trip(spec: RunSpec) -> None:
    """The paper's three controllers and the Lab 1 identification inputs arrive on the brick as
    their float32 values, and the brick generates their references."""
    check_round_trip(spec)


def test_random_specs_round_trip() -> None:
    """450 seeded random specs of every kind and order 0..8 round-trip."""
    specs = all_specs()[len(NAMED) :]
    assert {p.kind_code(s.reference) for s in specs} == set(range(6))
    for spec in specs:
        check_round_trip(spec)


def check_round_trip(spec: RunSpec) -> None:
    messages = up.encode_spec(spec)
    assert all(0 < len(m) <= p.MAX_MESSAGE_CHARS and m.isascii() for m in messages)
    mirror = BrickMirror()
    assert upload(mirror, messages) == p.Reason.NONE
    sets = up.parameter_sets(spec)
    assert mirror.replies == [f"A{s.index}:{s.checksum}" for s in sets]
    assert all(replies.parse_ack(r).ok for r in mirror.replies)
    tables = up.spec_tables(spec)
    n_used = len(tables.floats)
    n_ints = p.N_INT if isinstance(spec.reference, Chirp) else p.N_INT_BASIC
    assert mirror.iv == [*tables.ints, *[0] * (p.N_INT - n_ints)]
    assert len(tables.ints) == n_ints
    assert [float(v) for v in mirror.fv[:n_used]] == list(tables.floats)
    assert all(v == 0 for v in mirror.fv[n_used:])
    # Documented precision: float32 nearest, relative error ≤ 2**-24, tiny values flushed.
    for original, got in zip(spec_floats(spec), mirror.fv[3:n_used], strict=True):
        assert abs(float(got) - original) <= 2**-24 * abs(original) + 2.0**-126
    order = spec.controller.order
    assert mirror.iv[p.I_ORDER] == order and n_used == 5 + order * (order + 5)
    assert mirror.iv[p.I_TS] == spec.ts_ms and mirror.iv[p.I_N] == spec.n_samples
    assert mirror.iv[p.I_UMAX] == spec.limits.u_max
    check_reference(spec, mirror)


def check_reference(spec: RunSpec, mirror: BrickMirror) -> None:
    """The brick's generator reproduces ``spec.reference`` at every sample instant."""
    mirror.start()
    ref = spec.reference
    worst = 0.0
    for k in range(min(spec.n_samples, 3000)):
        t_ms = k * spec.ts_ms
        expected = ref.value(t_ms / 1000.0)
        got = float(mirror.reference(t_ms))
        if isinstance(ref, Step | Pulse):
            assert got == float(F32(expected)) or near_pulse_edge(ref, t_ms / 1000.0), (ref, k)
        elif isinstance(ref, Chirp) and not 0.0 <= t_ms / 1000.0 - ref.delay_s <= ref.sweep_s:
            assert got == float(F32(ref.offset)), (ref, k)  # exactly the offset off the sweep
        else:
            worst = max(worst, abs(got - expected) / reference_scale(ref, t_ms / 1000.0))
    # Ramp: float32 arithmetic; sine and chirp: polynomial, float32 and 2**-60-cycle phase
    # steps (PROTOCOL.md).
    assert worst <= 4e-7


def near_pulse_edge(ref: Reference, t_s: float) -> bool:
    """True within 1.5 µs of a pulse edge: there the runner works in whole microseconds, and the
    runtime's binary fmod may put a period start at the end of the previous period."""
    if not isinstance(ref, Pulse) or t_s < ref.delay_s:
        return False
    phase = math.fmod(t_s - ref.delay_s, ref.period_s)
    return min(abs(phase - ref.width_s), phase, ref.period_s - phase) < 1.5e-6


def reference_scale(ref: Reference, t_s: float) -> float:
    if isinstance(ref, Ramp):
        return abs(ref.offset) + abs(ref.slope_per_s) * max(t_s, ref.delay_s, 1.0) + 1e-30
    assert isinstance(ref, Sine | Chirp)
    return abs(ref.offset) + abs(ref.amplitude) + 1e-30


def motor_plant(ts_ms: int) -> Callable[[int], int]:
    """A crude integer-angle motor (first-order speed) to close the loop in tests."""
    state = {"w": 0.0, "theta": 0.0}
    alpha = math.exp(-ts_ms / 25.0)

    def step(u: int) -> int:
        state["theta"] += state["w"] * ts_ms / 1000.0
        state["w"] = alpha * state["w"] + (1 - alpha) * 8.34 * u * 6.0
        return round(state["theta"])

    return step


@pytest.mark.parametrize("name", list(NAMED))
def test_the_brick_control_step_matches_the_runtime(name: str) -> None:
    """Replaying the runtime's closed-loop angles, the brick's u equals the runtime's (rounding
    ties of float32 against float64 may differ by one)."""
    spec = NAMED[name]()
    runtime = ControllerRuntime(spec)
    plant = motor_plant(spec.ts_ms)
    y = 0
    while not runtime.done:
        sample = runtime.step(runtime.time_of(len(runtime.samples)), y)
        y = plant(sample.u)
    mirror = BrickMirror()
    assert upload(mirror, up.encode_spec(spec)) == p.Reason.NONE
    mirror.start()
    diffs = []
    for k, sample in enumerate(runtime.samples):
        r = mirror.reference(k * spec.ts_ms)
        diffs.append(mirror.control(r, int(sample.y_deg)) - sample.u)
    assert mirror.reason == p.Reason.NONE
    assert max(abs(d) for d in diffs) <= 1
    assert sum(d != 0 for d in diffs) <= len(diffs) // 100


def test_max_angle_and_nonfinite_stop_like_the_runtime() -> None:
    """|y| above the limit stops with u = 0; so does an overflowing controller."""
    spec = RunSpec(10, 1.0, Step(5), limits=Limits(max_angle_deg=30.5))
    mirror = BrickMirror()
    upload(mirror, up.encode_spec(spec))
    mirror.start()
    assert mirror.control(F32(5), 30) == 5
    assert mirror.control(F32(5), -31) == 0 and mirror.reason == p.Reason.MAX_ANGLE
    unstable = LtiController(
        np.array([[1e20]]),
        np.zeros((1, 2)),
        np.array([[1.0]]),
        np.zeros((1, 2)),
        np.zeros((1, 1)),
        np.array([1.0]),
    )
    mirror = BrickMirror()
    upload(mirror, up.encode_spec(RunSpec(10, 1.0, Step(0), controller=unstable)))
    mirror.start()
    us = [mirror.control(F32(0), 0) for _ in range(3)]
    assert us == [1, 100, 0] and mirror.reason == p.Reason.NONFINITE


# ---------------------------------------------------------------- checksums and acks


def test_a_corrupted_or_missing_message_is_detected() -> None:
    """Changing one character, dropping or reordering a message makes the set fail (NAK); the go
    message is then refused until the set is re-sent."""
    spec = state_feedback_estimator()
    sets = up.parameter_sets(spec)
    target = next(s for s in sets if len(s.writes) >= 2)
    corruptions: dict[str, Callable[[list[str]], list[str]]] = {
        "digit changed": lambda w: [w[0].replace("1", "2", 1), *w[1:]],
        "message missing": lambda w: w[1:],
        "messages swapped": lambda w: [w[1], w[0], *w[2:]],
    }
    for how, corrupt in corruptions.items():
        writes = corrupt(list(target.writes))
        assert p.checksum(writes) != target.checksum or len(writes) != len(target.writes), how
        mirror = BrickMirror()
        for s in sets:
            msgs = [*writes, s.messages[-1]] if s is target else s.messages
            upload(mirror, msgs)
        ack = replies.parse_ack(mirror.replies[target.index])
        assert not ack.ok, how
        assert upload(mirror, [up.go_message(len(sets))]) == p.Reason.BAD_SPEC, how
        upload(mirror, target.messages)  # the PC re-sends the set
        assert replies.parse_ack(mirror.replies[-1]) == replies.Ack(
            target.index, target.checksum, ok=True
        )
        assert upload(mirror, [up.go_message(len(sets))]) == p.Reason.NONE, how


def test_a_lost_set_end_leaves_the_set_unacknowledged() -> None:
    """Without its end message a set gets no reply; its re-sent copy is acknowledged at once
    (its first write, in lower case, restarts the set checksum)."""
    sets = up.parameter_sets(pid_like())
    mirror = BrickMirror()
    upload(mirror, list(sets[0].writes))
    assert mirror.replies == []
    upload(mirror, sets[0].messages)
    assert mirror.replies == [f"A0:{sets[0].checksum}"]


def test_checksum_vector() -> None:
    """Fletcher-16 over the ASCII codes plus separator 10 per message."""
    assert p.checksum([]) == 0
    assert p.checksum(["A"]) == (65 + 75) * 256 + 75
    assert p.checksum(["ab", "c"]) != p.checksum(["a", "bc"])


def test_float_tokens() -> None:
    """Tokens are exact float32 values m·2^e with odd m."""
    assert [p.encode_float(v) for v in (0.0, 1.0, -0.5, 20.0, 3.0)] == [
        "0",
        "1",
        "-1p-1",
        "5p2",
        "3",
    ]
    assert p.encode_float(0.1) == "13421773p-27"
    assert p.decode_float("13421773p-27") == float(F32(0.1))
    assert p.encode_float(1e-40) == "0"
    with pytest.raises(p.ProtocolError):
        p.encode_float(1e39)
    for bad in ("", "p3", "1p", "16777216", "1p128", "1.5", "0x10", "1 "):
        with pytest.raises(p.ProtocolError):
            p.decode_float(bad)


def test_specs_the_runner_cannot_hold_are_refused() -> None:
    """Too many samples and float32 overflow are clear errors, not silent changes."""
    with pytest.raises(p.ProtocolError, match="samples"):
        up.encode_spec(RunSpec(1, 30.0, Step(1)))
    huge = LtiController(
        np.zeros((0, 0)),
        np.zeros((0, 2)),
        np.zeros((1, 0)),
        np.array([[1e300, 0.0]]),
        np.zeros((0, 1)),
        np.zeros(0),
    )
    with pytest.raises(p.ProtocolError, match="float32"):
        up.encode_spec(RunSpec(10, 1.0, Step(1), controller=huge))
    with pytest.raises(p.ProtocolError, match="2147 Hz"):
        up.encode_spec(RunSpec(10, 1.0, Chirp(1.0, 0.5, 2500.0, 1.0)))
    assert up.spec_tables(RunSpec(1000, 20000.0, Chirp(1.0, 0.0, 0.4, 1e6))).ints[p.I_P3] == 10**9


def test_chirp_tables_hold_the_phase_recursion_exactly() -> None:
    """Start, step and change of the phase are the exact φ of the sample instants to 2**-60
    cycles, and the sweep starts and ends at the runtime's samples."""
    ref = Chirp(30.0, 0.1, 5.0, 20.0, delay_s=1.0005, offset=2.5)
    tables = up.spec_tables(RunSpec(10, 30.0, ref))
    iv = tables.ints

    def phase(t_ms: int) -> Fraction:
        tau = Fraction(t_ms, 1000) - Fraction(ref.delay_s)
        rate = (Fraction(ref.f1_hz) - Fraction(ref.f0_hz)) / (2 * Fraction(ref.sweep_s))
        return Fraction(ref.f0_hz) * tau + rate * tau * tau

    def slots(cycles: Fraction) -> int:
        return round(cycles * 2**60) % 2**60

    def got(slot: int) -> int:
        return iv[slot] * 2**30 + iv[slot + 1]

    assert (iv[p.I_KIND], iv[p.I_DMS], iv[p.I_P1], iv[p.I_P2], iv[p.I_P3]) == (
        4,
        1001,
        500,
        21010,
        20000,
    )
    assert (iv[p.I_F0], iv[p.I_F1]) == (100_000, 5_000_000)
    assert got(p.I_PH) == slots(phase(1010))  # the first sample at or after 1.0005 s
    assert got(p.I_DPH) == slots(phase(1020) - phase(1010))
    assert got(p.I_DDPH) == slots(phase(1030) - 2 * phase(1020) + phase(1010))
    assert tables.floats[:3] == (2.5, 30.0, 0.0)
    on = [k for k in range(3000) if ref.value(k / 100) != ref.offset]
    assert (on[0] * 10, (on[-1] + 1) * 10) == (1010, iv[p.I_P2])


# ---------------------------------------------------------------- replies, batches, log


def test_replies_parse_strictly() -> None:
    """Acks, NAKs and status decode; anything malformed is a ProtocolError with a reason."""
    assert replies.parse_ack("A3:4660") == replies.Ack(3, 4660, ok=True)
    assert replies.parse_ack("N3:2 17") == replies.Ack(3, 17, ok=False, count=2)
    status = replies.parse_status("V1:2 4 123 7")
    assert status == replies.Status(1, p.State.DONE, p.Reason.WATCHDOG, 123, 7)
    for bad in ("A3", "A:1", "A3:1 2", "Ax:1", "N3:1", "Z3:1", "A3:-", "A3:99999999999"):
        with pytest.raises(p.ProtocolError):
            replies.parse_ack(bad)
    for bad in ("V1:2 4 123", "V1:9 0 0 0", "V1:0 42 0 0", "V1:0  0 0 0"):
        with pytest.raises(p.ProtocolError):
            replies.parse_status(bad)


def live_batches(samples: list[tuple[int, int]]) -> list[str]:
    """live_add/flush_live of runner.nxc."""
    out: list[str] = []
    live = ""
    for k, (y, u) in enumerate(samples):
        live = f"B{k}:" if not live else live + " "
        live += f"{y},{u}"
        if len(live) > 40:
            out.append(live)
            live = ""
    if live:
        out.append(live)
    return out


def test_live_batches_fit_and_parse() -> None:
    """Worst-case batches stay within 58 characters and decode to the samples sent."""
    rng = random.Random(7)
    samples = [
        (rng.choice([-(2**31), 2**31 - 1, rng.randrange(-999, 999)]), -100) for _ in range(500)
    ]
    batches = live_batches(samples)
    assert max(len(b) for b in batches) <= p.MAX_MESSAGE_CHARS
    decoded: list[tuple[int, int]] = []
    for text in batches:
        batch = replies.parse_batch(text)
        assert batch.first_index == len(decoded)
        decoded += zip(batch.y_deg, batch.u, strict=True)
    assert decoded == samples
    for bad in ("B0:", "B0:1", "B0:1,2,3", "B0:1,200", "B:1,2", "B0:1,2 ", "C0:1,2"):
        with pytest.raises(p.ProtocolError):
            replies.parse_batch(bad)


def sample_log_bytes() -> bytes:
    """A log written byte by byte as runner.nxc's Write calls do (independent of encode_log)."""
    out = bytearray(b"NXL" + bytes([1]) + (10).to_bytes(2, "little") + (500).to_bytes(4, "little"))
    for r, y, u, late in [(20.0, 0, 20, 0), (20.0, -3, 20, 1), (0.0, 5, -7, 126)]:
        out += struct.pack("<f", r) + y.to_bytes(4, "little", signed=True)
        out += u.to_bytes(1, "little", signed=True) + late.to_bytes(1, "little", signed=True)
    out += (3).to_bytes(4, "little") + (126).to_bytes(4, "little") + bytes([127, 2])
    return bytes(out) + bytes(40)  # the rest of the preallocated file


def test_a_sample_log_parses() -> None:
    """Header, samples and trailer decode to columns t_s, r, y_deg, u."""
    log = replies.parse_log(sample_log_bytes())
    assert (log.version, log.ts_ms, log.planned_samples) == (1, 10, 500)
    assert log.reason == p.Reason.MAX_ANGLE and log.max_late_ms == 126
    cols = log.columns()
    assert cols.shape == (4, 3)
    np.testing.assert_array_equal(cols[0], [0.0, 0.01, 0.02])
    np.testing.assert_array_equal(cols[1:], [[20, 20, 0], [0, -3, 5], [20, 20, -7]])
    np.testing.assert_array_equal(log.late_ms, [0, 1, 126])
    samples = [(20.0, 0, 20, 0), (20.0, -3, 20, 1), (0.0, 5, -7, 126)]
    assert replies.encode_log(10, 500, samples, p.Reason.MAX_ANGLE) == sample_log_bytes()[:-40]


def test_malformed_logs_are_refused() -> None:
    """Bad magic, a missing trailer, a wrong count or an impossible power are errors."""
    good = sample_log_bytes()
    cases = {
        "magic": b"NXT" + good[3:],
        "truncated": good[:30],
        "count": good[:40] + (2).to_bytes(4, "little") + good[44:],
        "power": good[:18] + bytes([101]) + good[19:],
        "short": good[:12],
    }
    for name, data in cases.items():
        with pytest.raises(p.ProtocolError):
            replies.parse_log(data)
        assert name
    assert replies.log_size_bytes(1000) == 10_020
