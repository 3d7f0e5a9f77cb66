"""The NXT battery: open-circuit voltage, internal resistance, and the motor gain it sets.

The motor gain scales with ``1.089·Vb − 0.625`` (nxt-hardware.md §7), normalised here so that
the paper's k = 8.34 °/(s·power unit) holds at the nominal terminal voltage of 7.5 V (the doc
quotes k ≈ 8.4 at 7.5 V; the same law gives k = 10.15, i.e. 169 rpm at power 100, at 9 V).

Sag: the terminal voltage is ``Vb = V_oc − R_int·I``. The battery current is the PWM-averaged
motor current, ``I = |u|/100 · |i_m|``, and the motor current is proportional to the part of the
drive not balanced by back-EMF, ``i_m = STALL_A_PER_UNIT·(a − ω/k)`` (a: drive in power units,
ω: speed in °/s): about 1.7 A at stall and power 100, a few tens of mA running free. Friction is
a torque, so it stays fixed in nominal power units; a low battery therefore also raises the
breakaway power the controller has to command.
"""

from __future__ import annotations

from dataclasses import dataclass

NOMINAL_V = 7.5
LOW_V = 6.5
STALL_A_PER_UNIT = 0.017


def gain_factor(terminal_v: float, nominal_v: float = NOMINAL_V) -> float:
    """Motor gain at ``terminal_v`` [V] relative to ``nominal_v`` [V] (1.0 at nominal, ≥ 0)."""
    return max(0.0, 1.089 * terminal_v - 0.625) / (1.089 * nominal_v - 0.625)


@dataclass(frozen=True)
class BatteryParams:
    """Open-circuit voltage ``open_circuit_v`` [V] and internal resistance ``internal_ohm`` [Ω].

    The defaults are a rechargeable pack at the nominal 7.5 V with 0.75 Ω (the doc gives
    0.5–1 Ω); 9 V is a fresh alkaline set, below 6.5 V the brick reports a low battery.
    """

    open_circuit_v: float = NOMINAL_V
    internal_ohm: float = 0.75

    def terminal_v(self, current_a: float) -> float:
        """Terminal voltage [V] while ``current_a`` [A] is drawn (never below 0)."""
        return max(0.0, self.open_circuit_v - self.internal_ohm * current_a)


def motor_current_a(u_power: int, drive: float, speed_deg_s: float, k_deg_s: float) -> float:
    """Battery current [A] at power ``u_power`` with drive state ``drive`` [power units] and
    speed ``speed_deg_s`` [°/s] on a motor of nominal gain ``k_deg_s`` [°/(s·power unit)]."""
    torque_units = drive - speed_deg_s / k_deg_s
    return abs(u_power) / 100.0 * abs(torque_units) * STALL_A_PER_UNIT
