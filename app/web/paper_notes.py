"""*Notes on the paper* for instructors: its slips, and where the motor disagrees with it.

Each note says what the paper says, what is right, and how nxtlab treats it, with the figures
that show it. Every figure is recomputed independently (python-control, scipy, the simulator)
by tests/app/test_paper_notes.py, which also checks that the page shows it as written here.
The page itself is ``/worksheets/paper-notes`` (course staff; app/web/router.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final


@dataclass(frozen=True)
class Figure:
    """One number of a note: what it is, its value, and how the page writes it."""

    label: str
    value: float
    unit: str = ""
    digits: int = 3

    @property
    def text(self) -> str:
        """The value as the page shows it: ``digits`` significant digits (trailing zeros kept,
        2.30), then the unit."""
        number = f"{self.value:#.{self.digits}g}".rstrip(".")
        return (
            f"{number} {self.unit}".strip() if self.unit not in ("°", "%") else number + self.unit
        )


@dataclass(frozen=True)
class PaperNote:
    """One slip or disagreement: ``paper`` (what it says), ``right`` (what holds), ``nxtlab``
    (what the system does about it) and its ``figures``."""

    key: str
    title: str
    paper: str
    right: str
    nxtlab: str
    figures: tuple[Figure, ...] = ()


SLIPS: Final = (
    PaperNote(
        "kp-eq4",
        "Eq. 4: kp = α₃/(Kωn²)",
        "kp = α₃/(K·ωn²), with K the state-feedback vector [k₁, k₂, k₃].",
        "The plant gain k is meant: kp = α₃/(k·ωn²). With (ζ̄, ω̄n, p) = (0.5, 40, 60), "
        "α₃ = p·ω̄n² = 96000 and k·ωn² = 8.34·1600 = 13344; K = [20, 2400, 0] and the closed "
        "loop's DC gain is exactly 1.",
        "The Lab 3 page computes eq. 4 with the plant gain k and shows the kp it gives.",
        (Figure("kp of eq. 4 (continuous)", 7.194245, digits=7),),
    ),
    PaperNote(
        "settling-overshoot",
        "ts = 4.6/(ζωn) and e^(−πζ/√(1−ζ²)) = Mₙ at ζ = 1",
        "ζ and ωn can be found from the differentiated pulse response with ts = 4.6/(ζωn) and "
        "the overshoot formula.",
        "Both are formulas of an underdamped response's envelope. At ζ = 1 the speed response "
        "is 1 − (1 + ωn·t)·e^(−ωn·t): it settles within 1 % at 6.638/ωn (0.166 s at 40 rad/s), "
        "not 4.6/ωn (0.115 s), so reading ωn from the formula gives 27.7 rad/s instead of 40. "
        "The overshoot formula divides by zero at ζ = 1, and every ζ ≥ 1 has no overshoot, so "
        "no overshoot cannot tell which ζ.",
        "Lab 1 fits ζ and ωn by least squares on the exact zero-order-hold simulation and "
        "estimates ωn = 2/lag from the lag of the ramp asymptote behind k/s (2ζ/ωn = 0.050 s); "
        "the Lab 1 worksheet asks whether the two formulas can give ωn here (they cannot).",
        (
            Figure("1 % settling ωn·ts at ζ = 1", 6.638, digits=4),
            Figure("10–90 % rise ωn·tr at ζ = 1", 3.358, digits=4),
            Figure("ωn read from ts = 4.6/(ζωn)", 27.7, "rad/s"),
        ),
    ),
    PaperNote(
        "417-deg",
        "“417° at around t = 2.5 s”",
        "Comparing the area of u with the sensor reading at about t = 2.5 s, k = 417/(2.5·20).",
        "417° = k·A·width = 8.34·20·2.5 is the whole angle one pulse gains, reached when the "
        "motor has coasted to rest. At t = 2.5 s, when the pulse ends, the model is at ≈ 410°: "
        "it lags the area by k·A·2ζ/ωn = 8.34°.",
        "The area method on the Lab 1 page uses the angle gained per pulse once the motor has "
        "stopped, k·A·width for any ζ and ωn.",
        (
            Figure("model angle at t = 2.5 s", 408.66, "°", digits=5),
            Figure("angle gained by the pulse", 417.0, "°"),
        ),
    ),
    PaperNote(
        "small-gamma",
        "“Small γ may destabilize the estimator” (and Fig. 11(b))",
        "Small γ may destabilize the estimator, or the system, as Fig. 11(b) indicates.",
        "The estimator's poles are γ times the controller's: for γ = 0.84 they are at "
        "s = −16.8 ± 29.1j and −50.4 (|z| = 0.845 and 0.604 at 10 ms), in the left half-plane "
        "for every γ > 0. By the separation principle, with an exact model the response to r "
        "does not depend on γ at all; a slow estimator only loses margin. Fig. 11(b)'s "
        "degradation comes from something outside the model.",
        "The Lab 3 page reports each design's margins (the loop cut at y, estimator included) "
        "and does not expect γ = 0.84 to be unstable; the difference shows on a model mistuned "
        "on purpose (below).",
        (
            Figure("largest |z| of the γ = 0.84 estimator at 10 ms", 0.8454, digits=3),
            Figure("gain margin, γ = 10, 10 ms", 2.97),
            Figure("gain margin, γ = 0.84, 10 ms", 2.30),
        ),
    ),
    PaperNote(
        "fig7",
        "Fig. 7's caption",
        "“Effect of I gain on the model's output to a ramp input”; the text speaks of “three "
        "different values of k_1”.",
        "Fig. 7 is the motor's measured output (the text: it shows “the turning behavior of the "
        "LEGO motor”), and the gain varied is the integral gain kᵢ.",
        "The Lab 2 page's “On the motor (Fig. 7)” plot draws the measurement over the "
        "prediction, labelled as such.",
    ),
    PaperNote(
        "fig3",
        "“k_p/s” in Fig. 3",
        "Fig. 3's caption calls the first model “Model 1 [k_p/s]”.",
        "Model 1 is the integrator k/s with the plant gain k = 8.34 [°/(s·power unit)]; there "
        "is no controller, so no kp, in Lab 1.",
        "The Lab 1 page calls it k/s.",
    ),
    PaperNote(
        "mn",
        "“Mₙ” for Mₚ",
        "e^(−πζ/√(1−ζ²)) = Mₙ.",
        "The peak overshoot is Mₚ; n belongs to ωn.",
        "nxtlab writes Mp, as the Lab 1 worksheet does.",
    ),
    PaperNote(
        "ts-fact",
        "“Smaller Ts lets the discrete output come closer to the continuous input”",
        "Lab 2's fact 3.",
        "The continuous *output* is meant. It holds for the prediction, and it is masked on the "
        "motor (see encoder masking below).",
        "The Lab 2 page compares the two outputs for the chosen Ts and offers Ts up to 50 ms.",
    ),
)

OBSERVATIONS: Final = (
    PaperNote(
        "friction",
        "Friction and the ζ, ωn fit",
        "Eq. 1 (ζ ≈ 1, ωn = 40 rad/s) is matched to the sensor output by trial.",
        "Fitted to a real motor's pulse, the linear eq. 1 absorbs stick-slip friction into ζ and "
        "ωn. On the 15 demo stations, each exactly critically damped, the linear fit gives ζ "
        "between 0.64 and 0.96 and ωn up to 39 % low.",
        "Lab 1 fits a grey-box model with Coulomb friction (and the dead zone it implies) by "
        "default on motor data, which recovers each station's ωn within 10 %; the linear eq. 1 "
        "fit stays a choice, with a warning when the ways to ωn disagree.",
        (
            Figure("lowest ζ of the linear fit on the demo stations", 0.64, digits=2),
            Figure("largest ωn error of the linear fit", 39.0, "%", digits=2),
        ),
    ),
    PaperNote(
        "margins",
        "Margins: where the loop is cut",
        "The paper reports no margins. Cut at the plant input with the full state measured, a "
        "continuous design has an infinite gain margin and a phase margin of 56.7° for every γ, "
        "which says nothing about the estimator.",
        "Continuous and discrete margins compare only for the same cut. nxtlab cuts at y with "
        "the estimator in the loop, from the loop's frequency response on a dense grid (never "
        "polynomial roots, which give 1.25° for a 37° margin at Ts = 1 ms); an unstable loop "
        "has no margins.",
        "Lab 2 and Lab 3 report margins so, and “none” for an unstable loop.",
        (
            Figure("phase margin cut at the plant input, full state, continuous", 56.7, "°"),
            Figure("gain margin, γ = 10, continuous", 13.6),
            Figure("phase margin, γ = 10, continuous", 53.0, "°"),
            Figure("gain margin, γ = 0.84, continuous", 2.80),
            Figure("phase margin, γ = 0.84, continuous", 37.0, "°"),
            Figure("phase margin, γ = 10, 10 ms", 44.9, "°"),
            Figure("phase margin, γ = 0.84, 10 ms", 38.3, "°"),
            Figure("phase margin, γ = 0.84, 1 ms", 37.1, "°"),
            Figure("gain margin, K = 0 (output feedback only), 10 ms", 1.075, digits=4),
        ),
    ),
    PaperNote(
        "saturation",
        "Saturation in Lab 3's 90° pulse",
        "Fig. 11 runs the designs on a 90° pulse.",
        "At the step the feedforward asks for kp·90 = 583 power units (kp = 6.477 at 10 ms), "
        "clipped to ±100: the motor rises at full power and the overshoot of γ = 10 on the "
        "simulated stations (2–8 %) is not the linear design's 12.2 %. A step stays linear up "
        "to 100/kp ≈ 15°, where the 1° encoder reads the overshoot in steps of about 7 %.",
        "The predictions run the compiled controller on the model with the power clipped at "
        "±100, so they show the same saturation as the motor.",
        (
            Figure("power asked at a 90° step", 583.0, digits=3),
            Figure("largest linear step", 15.4, "°"),
            Figure("linear design's step overshoot (continuous)", 12.2, "%"),
        ),
    ),
    PaperNote(
        "gamma-mistuned",
        "γ on a mistuned model",
        "Fig. 11(b): γ = 0.84 degrades the response.",
        "With an exact model γ = 0.84 and γ = 10 give the same response. With a design model "
        "whose k is half the motor's, the slow estimator's loss of margin shows: at 10 ms "
        "γ = 10 keeps a gain margin of 1.48 (phase margin 22.5°), γ = 0.84 only 1.15 (8.1°), "
        "so it overshoots and rings more.",
        "Ask students to design for a model mistuned on purpose and run γ = 10 and γ = 0.84; "
        "the Lab 3 page shows both designs' margins.",
        (
            Figure("gain margin, γ = 10, k of the model = k/2, 10 ms", 1.48),
            Figure("phase margin, γ = 10, k of the model = k/2, 10 ms", 22.5, "°"),
            Figure("gain margin, γ = 0.84, k of the model = k/2, 10 ms", 1.15),
            Figure("phase margin, γ = 0.84, k of the model = k/2, 10 ms", 8.1, "°", digits=2),
        ),
    ),
    PaperNote(
        "limit-cycle",
        "An unstable Lab 2 loop on the motor",
        "Fig. 5(a): kp = 10 is unstable.",
        "On the motor the instability does not grow: the power saturates at ±100 and the angle "
        "settles into a limit cycle that still follows the ramp on average (kp = 10 at 10 ms, "
        "90 °/s: mean error about 2°, swinging about ±15–18°, power at ±100 about half the "
        "time). A student may conclude “it follows the ramp, so it is stable”.",
        "The Lab 2 page (and the API's notes) say so under the prediction of any unstable gain "
        "set.",
        (Figure("critical kp at 10 ms (zoh plant)", 6.964, digits=4),),
    ),
    PaperNote(
        "encoder",
        "Encoder masking of the effect of Ts",
        "Smaller Ts brings the discrete output closer to the continuous one.",
        "True of the prediction, but the encoder counts whole degrees: through it, the paper's "
        "model (no friction) differs from the continuous prediction by 0.40° RMS at Ts = 1 ms "
        "and 0.46° at 20 ms (kp = 0.5 on the 90 °/s ramp), and friction adds far more. The "
        "effect of Ts shows in the critical gain, and on the motor at 50 ms, where kp = 5 is "
        "unstable although the continuous loop is stable up to 9.59.",
        "Lab 2 and Lab 3 offer Ts = 1, 5, 10, 20 and 50 ms; Lab 2 says this under its "
        "continuous-versus-discrete plot. Model answers that expect a visible difference "
        "between 1 and 20 ms on the motor should be worded accordingly.",
        (
            Figure("RMS against continuous, 1 ms", 0.40, "°", digits=2),
            Figure("RMS against continuous, 20 ms", 0.46, "°", digits=2),
            Figure("RMS against continuous, 50 ms", 0.62, "°", digits=2),
            Figure("critical kp at 50 ms (zoh plant)", 3.687, digits=4),
            Figure("critical kp, continuous", 9.592, digits=4),
        ),
    ),
)
