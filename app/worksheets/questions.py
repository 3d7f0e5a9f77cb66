"""The content of a worksheet template: sections of typed questions (pydantic, stored as JSON).

Each question has a ``key`` unique in its template; answers are stored under it. Questions with
a known truth (a number's ``expected`` value, a choice's ``expected`` option) are checked
automatically; a free-text question's ``model_answer`` guides the grader, who marks it matched.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated, Literal, Self

from pydantic import BaseModel, ConfigDict, Field, model_validator

from app.core.inputs import MultilineText
from app.core.inputs import Text as OneLine

Key = Annotated[str, Field(pattern=r"^[a-z][a-z0-9_]{0,63}$", description="a-z, 0-9, _")]
Text = Annotated[MultilineText, Field(max_length=4000)]


class SectionKind(StrEnum):
    """The three parts of the paper's form (Section IV)."""

    INSTRUCTION = "instruction"
    """What to do: the experiments to run, with their evidence."""
    OBSERVATION = "observation"
    """What the experiments showed."""
    CONCLUSION = "conclusion"
    """How the observations relate to the theory."""


class TruthSource(StrEnum):
    """A quantity whose true value may come from a model: ``plant.*`` from the calibrated model
    of the station the team used, ``model.*`` from the team's saved model (what the Lab 2 page
    computes for the student's own model)."""

    PLANT_K = "plant.k"
    """The gain k of eq. (1) [deg/s per power unit]."""
    PLANT_WN = "plant.wn_rad_s"
    """The natural frequency ωn [rad/s]."""
    PLANT_ZETA = "plant.zeta"
    """The damping ratio ζ."""
    PLANT_LAG = "plant.lag_s"
    """The ramp asymptote's lag 2ζ/ωn [s]."""
    PLANT_WN_AT_ZETA_1 = "plant.wn_at_zeta_1_rad_s"
    """The ωn of a ζ = 1 model with the station's lag 2ζ/ωn, i.e. ωn/ζ [rad/s] (Lab 1 has the
    student assume ζ = 1 and match ωn)."""
    PLANT_PULSE_ANGLE = "plant.pulse_angle_deg"
    """The angle gained by t = 2.5 s in the paper's first pulse (20 units from t = 0, Ts 10 ms)
    [deg]: the motor is still turning then, so this is below the pulse's total gain."""
    PLANT_AREA_GAIN = "plant.area_gain"
    """The area method's k on the station: the angle gained by t = 2.5 s of the paper's first
    pulse over the pulse's area (20 · 2.5) [deg/s per power unit]; below the fitted k, since
    the motor lags and (with friction) loses its dead zone's share of the input."""
    MODEL_RAMP_ERROR_KP_0_1 = "model.ramp_error_kp_0.1_s"
    """e_ss/R of P control with kp = 0.1 on the team's model: 1/(k·kp) [s]."""
    MODEL_RAMP_ERROR_KP_0_5 = "model.ramp_error_kp_0.5_s"
    """e_ss/R of P control with kp = 0.5 on the team's model: 1/(k·kp) [s]."""
    MODEL_KP_CRITICAL = "model.kp_critical"
    """The critical kp of the team's model under P control, continuous (2ζωn/k)."""
    MODEL_KP_CRITICAL_10MS = "model.kp_critical_10ms"
    """The critical kp of the team's model under P control at Ts = 10 ms (zoh plant)."""
    MODEL_LAB3_KP_CONTINUOUS = "model.lab3_kp_continuous"
    """Lab 3: kp of eq. 4 for the team's model with (ζ̄, ω̄n, p) = (0.5, 40, 60)."""
    MODEL_LAB3_K2_CONTINUOUS = "model.lab3_k2_continuous"
    """Lab 3: the second entry of eq. 4's K for the team's model, same poles."""
    MODEL_LAB3_KP_10MS = "model.lab3_kp_10ms"
    """Lab 3: kp of eq. 6 for the team's model at Ts = 10 ms, same poles."""
    MODEL_LAB3_GM_GAMMA_10 = "model.lab3_gain_margin_gamma_10"
    """Lab 3: the gain margin (loop cut at y, estimator in it) of the γ = 10 design at 10 ms."""
    MODEL_LAB3_GM_GAMMA_0_84 = "model.lab3_gain_margin_gamma_0.84"
    """Lab 3: the same for the γ = 0.84 design."""
    MODEL_LAB3_GM_LEFT_GAMMA_0_84 = "model.lab3_gain_margin_left_gamma_0.84_k_x0.5"
    """Lab 3's γ experiment: the gain margin left when the γ = 0.84 design for the team's model
    with k × 0.5 runs on the model itself (the design's margin × 0.5)."""


class _Question(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    key: Key
    prompt: Text = Field(min_length=1)
    points: float = Field(default=1.0, ge=0, le=100)
    help: Text = ""


class TextQuestion(_Question):
    """Free text; ``model_answer`` is shown to graders (and to the team once returned)."""

    kind: Literal["text"] = "text"
    model_answer: Text = ""
    max_length: int = Field(default=4000, ge=1, le=20000)


class NumberQuestion(_Question):
    """A number in ``unit``; correct within ``tolerance`` (absolute, or relative if
    ``relative``) of ``expected``, or of ``truth``'s value when its model is known."""

    kind: Literal["number"] = "number"
    unit: str = Field(default="", max_length=32)
    expected: float | None = None
    tolerance: float = Field(default=0.0, ge=0)
    relative: bool = False
    truth: TruthSource | None = None


class Option(BaseModel):
    """One choice of a multiple-choice question."""

    model_config = ConfigDict(extra="forbid")

    key: Key
    label: Text = Field(min_length=1)


class ChoiceQuestion(_Question):
    """One of ``options``; ``expected`` (an option key) is the correct one, if any."""

    kind: Literal["choice"] = "choice"
    options: list[Option] = Field(min_length=2, max_length=20)
    expected: str | None = None

    @model_validator(mode="after")
    def _expected_is_an_option(self) -> Self:
        keys = [o.key for o in self.options]
        if len(set(keys)) != len(keys):
            raise ValueError("option keys must be unique")
        if self.expected is not None and self.expected not in keys:
            raise ValueError(f"expected {self.expected!r} is not one of the options {keys}")
        return self


ReferenceKind = Literal["step", "pulse", "ramp", "sine", "chirp"]
ControllerKind = Literal["open_loop", "lti", "pid", "state_space"]


class _Evidence(_Question):
    """A question citing runs: the pickers offer the runs that fit it first."""

    reference_kinds: list[ReferenceKind] = Field(
        default_factory=list, max_length=5, description="runs with these inputs fit; [] any"
    )
    controller_kinds: list[ControllerKind] = Field(
        default_factory=list, max_length=4, description="runs with these controllers fit; [] any"
    )


class RunQuestion(_Evidence):
    """Attach one or more of the team's runs (``max_items``) as evidence."""

    kind: Literal["run"] = "run"
    max_items: int = Field(default=3, ge=1, le=20)


class PlotQuestion(_Evidence):
    """Attach a plot: one of the team's runs and which of its plots (drawn from the stored data
    on the review page, so it never goes stale or blurry)."""

    kind: Literal["plot"] = "plot"


class ModelQuestion(_Question):
    """Attach one of the team's saved (fitted) models."""

    kind: Literal["model"] = "model"


Question = Annotated[
    TextQuestion | NumberQuestion | ChoiceQuestion | RunQuestion | PlotQuestion | ModelQuestion,
    Field(discriminator="kind"),
]
PLOT_KINDS = ("angle", "input")
"""``angle``: reference r and angle y against time; ``input``: the motor power u."""


class Section(BaseModel):
    """One part of the form: its text (the steps, for the instruction part) and questions."""

    model_config = ConfigDict(extra="forbid")

    kind: SectionKind
    title: str = Field(min_length=1, max_length=200)
    text: Text = ""
    steps: list[Text] = Field(default_factory=list, max_length=30)
    questions: list[Question] = Field(default_factory=list, max_length=60)


class TemplateContent(BaseModel):
    """Everything an instructor edits in a template."""

    model_config = ConfigDict(extra="forbid")

    title: OneLine = Field(min_length=1, max_length=200)
    intro: Text = ""
    due_minutes: int = Field(default=90, ge=1, le=7 * 24 * 60, description="time to finish")
    immediate_feedback: bool = Field(
        default=False, description="show the automatic checks to the team as they answer"
    )
    sections: list[Section] = Field(min_length=1, max_length=10)

    @model_validator(mode="after")
    def _keys_are_unique(self) -> Self:
        keys = [q.key for s in self.sections for q in s.questions]
        repeated = sorted({k for k in keys if keys.count(k) > 1})
        if repeated:
            raise ValueError(f"question keys must be unique; repeated: {', '.join(repeated)}")
        return self


def questions_of(sections: list[Section]) -> dict[str, Question]:
    """Every question by key, in the order of the form."""
    return {q.key: q for s in sections for q in s.questions}


def parse_sections(raw: list[dict[str, object]]) -> list[Section]:
    """Stored sections (JSON) as models."""
    return [Section.model_validate(s) for s in raw]
