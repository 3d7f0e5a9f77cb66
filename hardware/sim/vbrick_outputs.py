"""The virtual brick's motor outputs: what SETOUTPUTSTATE sets and GETOUTPUTSTATE reads back.

The three counters of a port follow the encoder of the motor plugged into it; each has its own
zero, moved by RESETMOTORPOSITION (block tacho or rotation count) and by a program start or stop
(all three). A port without a motor reads 0 on every counter.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Final

from hardware.nxt.lcp import OutputMode, RunState

_STATE: Final = struct.Struct("<BbBBbBIiii")


@dataclass
class OutputPort:
    """One output's settings (as last set) and the encoder readings its counters start from."""

    power_pct: int = 0
    mode: int = 0
    regulation: int = 0
    turn_ratio: int = 0
    run_state: int = RunState.IDLE
    tacho_limit_deg: int = 0
    tacho_zero: int = 0
    block_zero: int = 0
    rotation_zero: int = 0

    @property
    def drive_pct(self) -> int:
        """The power the motor gets: the set power while MOTORON and not idle, else 0 (coast).

        Regulation and ramps are not modelled: a regulated or ramped port runs open loop at the
        set power (nxt-hardware.md §2: never use the firmware's regulation as the plant).
        """
        on = self.mode & OutputMode.MOTORON and self.run_state != RunState.IDLE
        return self.power_pct if on else 0

    def counts(self, encoder_deg: int) -> tuple[int, int, int]:
        """``(tacho, block_tacho, rotation)`` [deg] at the encoder reading ``encoder_deg``."""
        return (
            encoder_deg - self.tacho_zero,
            encoder_deg - self.block_zero,
            encoder_deg - self.rotation_zero,
        )

    def rezero(self, old_encoder_deg: int, new_encoder_deg: int) -> None:
        """Keep the counts while the encoder jumps from ``old_encoder_deg`` to ``new_…``."""
        shift = new_encoder_deg - old_encoder_deg
        self.tacho_zero += shift
        self.block_zero += shift
        self.rotation_zero += shift

    def limit_reached(self, encoder_deg: int) -> bool:
        """True when a tacho limit is set and the tacho count has travelled that far."""
        tacho = abs(encoder_deg - self.tacho_zero)
        return self.tacho_limit_deg > 0 and tacho >= self.tacho_limit_deg

    def pack(self, port: int, encoder_deg: int) -> bytes:
        """The 22 value bytes of a GETOUTPUTSTATE reply for ``port``."""
        settings = (self.power_pct, self.mode, self.regulation, self.turn_ratio)
        return _STATE.pack(
            port, *settings, self.run_state, self.tacho_limit_deg, *self.counts(encoder_deg)
        )


def fresh_port(encoder_deg: int) -> OutputPort:
    """A port as a program start or stop leaves it: idle, all counters 0 at ``encoder_deg``."""
    return OutputPort(tacho_zero=encoder_deg, block_zero=encoder_deg, rotation_zero=encoder_deg)
