"""The paper's three lab forms (Section III; numbers from shared/docs/control-reference.md).

Each lab's form has the paper's three parts: the instruction (the experiments of Section III,
with the runs and plots that show them were done), the observation (what Figs. 3, 5, 7 and 11
show) and the conclusion (the facts the paper lists, e.g. "state feedback outperforms output
feedback"). Numbers with a known truth are checked automatically within a tolerance; free text
carries a model answer for the grader.
"""

from __future__ import annotations

from typing import Any

from app.worksheets.paper_items import STABLE, YES_NO, choice, num, opts, text
from app.worksheets.paper_lab3 import LAB3
from app.worksheets.questions import TemplateContent

LAB1: dict[str, Any] = {
    "title": "Lab 1 — modelling the LEGO motor",
    "intro": "Find the transfer function of the motor from its response to a pulse input, first "
    "as k/s, then refined to eq. (1): k/s · ωn²/(s² + 2ζωn s + ωn²). Fill this form in as the "
    "experiment progresses and submit it by the end of the session.",
    "sections": [
        {
            "kind": "instruction",
            "title": "Instruction",
            "steps": [
                "On the Lab 1 page apply the pulse input u(t) = 20 for 2.5m ≤ t ≤ 2.5(m+1), "
                "m = 0, 2, 4, … (20 for 2.5 s, then 0 for 2.5 s), for 10 s at Ts = 10 ms.",
                "Watch the revolution sensor: while the input is a constant 20, what does the "
                "angle do?",
                "Compare the area of u(t) with the sensor reading at about t = 2.5 s to work "
                "out the gain k of k/s (the area method).",
                "Compare the measured angle with the simulated output of k/s around [0.5, 3] s "
                "(Fig. 3(b)).",
                "Refine the model to eq. (1). Assume ζ = 1 (the response looks well damped; a "
                "motor that overshoots needs ζ < 1) and adjust ωn by trial and error until the "
                "model's rise and settling match the measurement. Fit the model and save it as "
                "your team's model: Labs 2 and 3 use it.",
            ],
            "questions": [
                {
                    "kind": "run",
                    "key": "pulse_run",
                    "prompt": "Attach your pulse run.",
                    "max_items": 3,
                    "reference_kinds": ["pulse"],
                    "controller_kinds": ["open_loop"],
                },
                {
                    "kind": "plot",
                    "key": "pulse_plot",
                    "prompt": "Attach the plot of the angle against the input (Fig. 3(a)).",
                    "reference_kinds": ["pulse"],
                    "controller_kinds": ["open_loop"],
                },
            ],
        },
        {
            "kind": "observation",
            "title": "Observation",
            "questions": [
                choice(
                    "output_shape",
                    "While the input is held at 20, the angle…",
                    opts(
                        ("ramp", "increases linearly (a ramp)"),
                        ("settles", "settles at a constant value"),
                        ("oscillates", "oscillates"),
                    ),
                    "ramp",
                ),
                num(
                    "pulse_angle",
                    "Angle gained during the first pulse (read at t = 2.5 s)",
                    "°",
                    410.0,
                    0.15,
                    truth="plant.pulse_angle_deg",
                    help="Checked against your station's calibrated motor. The paper's 417° is "
                    "the pulse's total gain once the motor has stopped; at t = 2.5 s the motor "
                    "is still turning and has gained about 2ζ/ωn · k · 20 less (≈ 410° for the "
                    "paper's motor).",
                ),
                num(
                    "k",
                    "k from the area method",
                    "°/s per power unit",
                    8.34,
                    0.15,
                    truth="plant.area_gain",
                    help="k = angle / (area of the pulse) = angle / (2.5 · 20); the Lab 1 page "
                    "shows it under the area method. Checked against what the area method gives "
                    "on your station's calibrated motor: it is below the fitted k, because at "
                    "t = 2.5 s the motor still lags the input and friction eats part of it.",
                ),
                choice(
                    "integrator_match",
                    "Does the simulated k/s match the measured angle around [0.5, 3] s?",
                    opts(
                        ("yes", "Yes, closely"),
                        ("no", "No: the measured angle lags behind k/s after each edge"),
                    ),
                    "no",
                ),
                num("zeta", "The damping ratio ζ you chose", "", 1.0, 0.35, truth="plant.zeta"),
                num(
                    "wn",
                    "The natural frequency ωn that matches the measurement (with your ζ = 1)",
                    "rad/s",
                    40.0,
                    0.25,
                    truth="plant.wn_at_zeta_1_rad_s",
                    help="Checked against the ωn a ζ = 1 model needs to match your station's "
                    "calibrated lag 2ζ/ωn: a fit that frees ζ trades ζ against ωn on a motor "
                    "with friction, so its ωn alone is not comparable.",
                ),
                num(
                    "lag",
                    "The lag 2ζ/ωn of your model: the time by which its ramp asymptote lags "
                    "the input",
                    "s",
                    0.05,
                    0.3,
                    truth="plant.lag_s",
                    help="Compute it from your model's ζ and ωn. The hand estimate of the Lab 1 "
                    "page reads the measured ramp, which on a motor with friction also lags by "
                    "the time the motor takes to break away: it comes out longer.",
                ),
                {
                    "kind": "model",
                    "key": "fitted_model",
                    "prompt": "Attach the model you saved for your team.",
                },
            ],
        },
        {
            "kind": "conclusion",
            "title": "Conclusion",
            "questions": [
                text(
                    "why_integrator",
                    "Why does the model of the motor contain an integrator?",
                    "A constant input gives a ramp output: the angle is the integral of the "
                    "speed, so the motor behaves as k/s (with k = 8.34 by the area method).",
                ),
                text(
                    "why_refine",
                    "Why is k/s not good enough, and what does the "
                    "second-order factor of eq. (1) add?",
                    "k/s ignores the motor's lag: the measured angle starts more slowly than "
                    "k/s after each edge. ωn²/(s² + 2ζωn s + ωn²) adds it; ωn sets the rise "
                    "and settling time (≈ 40 rad/s, ζ = 1).",
                ),
                choice(
                    "formulas",
                    "Can ts = 4.6/(ζωn) and Mp = exp(−πζ/√(1−ζ²)) give ωn for this response?",
                    opts(
                        ("yes", "Yes"),
                        (
                            "no",
                            "No: they hold for underdamped responses; at ζ = 1 they "
                            "give an ωn about 30 % too low (27.7 instead of 40 rad/s for the "
                            "paper's motor)",
                        ),
                    ),
                    "no",
                ),
                text(
                    "model_issues",
                    "Name one thing that can make the identified model wrong.",
                    "Samples lost on the Bluetooth link; the motor does not run on low power "
                    "(a dead zone: one pulse height cannot separate it from k); the 1° encoder "
                    "truncation.",
                    points=1.0,
                ),
            ],
        },
    ],
}

LAB2: dict[str, Any] = {
    "title": "Lab 2 — PID control of the LEGO motor",
    "intro": "Design P and PI controllers for the model you identified in Lab 1, simulate them "
    "(continuous and discrete) and check the observations on the motor. kd = 0 throughout.",
    "sections": [
        {
            "kind": "instruction",
            "title": "Instruction",
            "steps": [
                "On the Lab 2 page simulate P control of your model with a ramp reference for "
                "kp = 0.1, 0.5 and 10 (kd = ki = 0), as in Fig. 5(a).",
                "Simulate kp = 0.5 with ki = 0, 5 and 10 (Fig. 5(b)).",
                "Compare the discrete loop (Ts = 10 ms, Tustin controller) with the continuous "
                "one, and try a smaller Ts.",
                "Run the discrete PI controller (kp = 0.5, Ts = 10 ms) on the motor for three "
                "values of ki that keep the loop stable, e.g. ki = 0, 2 and 5 (Fig. 7), and "
                "compare each measurement with its prediction.",
            ],
            "questions": [
                {
                    "kind": "run",
                    "key": "ki_runs",
                    "max_items": 3,
                    "prompt": "Attach your motor runs for the three values of ki.",
                    "controller_kinds": ["pid"],
                },
                {
                    "kind": "plot",
                    "key": "ki_plot",
                    "prompt": "Attach the plot of the run with ki = 5.",
                    "controller_kinds": ["pid"],
                },
            ],
        },
        {
            "kind": "observation",
            "title": "Observation",
            "questions": [
                choice(
                    "why_ramp",
                    "Why is the reference a ramp rather than a step?",
                    opts(
                        (
                            "type1",
                            "The loop is type 1: P control alone tracks a step "
                            "with no steady-state error",
                        ),
                        ("saturation", "A step would saturate the motor"),
                        ("speed", "The motor cannot follow a step"),
                    ),
                    "type1",
                ),
                num(
                    "ramp_error_01",
                    "Steady-state ramp error per unit slope, kp = 0.1",
                    "s",
                    1.19904,
                    0.1,
                    truth="model.ramp_error_kp_0.1_s",
                    help="e_ss / R for r = R·t, for your team's model (the paper's 1.199 s is "
                    "for its k = 8.34)",
                ),
                num(
                    "ramp_error_05",
                    "Steady-state ramp error per unit slope, kp = 0.5",
                    "s",
                    0.23981,
                    0.1,
                    truth="model.ramp_error_kp_0.5_s",
                    help="for your team's model (the paper's 0.240 s is for its k = 8.34)",
                ),
                choice("kp10", "With kp = 10 the closed loop is…", STABLE, "unstable"),
                num(
                    "kp_critical",
                    "Critical kp of the continuous loop",
                    "",
                    9.5923,
                    0.05,
                    truth="model.kp_critical",
                    help="for your team's model (the paper's 9.59 is for its motor)",
                ),
                num(
                    "kp_critical_discrete",
                    "Critical kp at Ts = 10 ms (zoh plant)",
                    "",
                    6.964,
                    0.05,
                    truth="model.kp_critical_10ms",
                    help="for your team's model (the paper's 6.96 is for its motor)",
                ),
                choice(
                    "ki10",
                    "With kp = 0.5 and ki = 10 the closed loop at Ts = 10 ms (what the motor "
                    "runs) is…",
                    STABLE,
                    "unstable",
                ),
                choice(
                    "ki_error",
                    "With kp = 0.5 and ki = 5 the steady-state ramp error is…",
                    opts(
                        ("zero", "zero"),
                        ("same", "the same as with P control"),
                        ("grows", "growing"),
                    ),
                    "zero",
                ),
                choice(
                    "smaller_ts",
                    "A smaller Ts makes the discrete output…",
                    opts(
                        ("closer", "closer to the continuous one"),
                        ("further", "further from the continuous one"),
                        ("same", "no different"),
                    ),
                    "closer",
                ),
                choice("agree", "Do the motor runs agree with the simulations?", YES_NO, "yes"),
            ],
        },
        {
            "kind": "conclusion",
            "title": "Conclusion",
            "questions": [
                text(
                    "effect_kp",
                    "What does a larger kp do?",
                    "It reduces the steady-state ramp error (e_ss/R = 1/(k·kp)), but too large a "
                    "kp makes the loop unstable: with kp = 10 the loop is unstable (critical kp "
                    "9.59 continuous, 6.96 at Ts = 10 ms for the paper's motor).",
                ),
                text(
                    "effect_ki",
                    "What does a nonzero ki do?",
                    "It gives perfect steady-state tracking (no ramp error), but too large a ki "
                    "makes the loop unstable (ki = 10 at kp = 0.5 and Ts = 10 ms).",
                ),
                text(
                    "effect_kd",
                    "What would D control do (not tried in this session)?",
                    "It does not improve tracking much but allows a larger kp before the loop "
                    "becomes unstable; it makes the loop sensitive to high-frequency noise.",
                    points=1.0,
                ),
            ],
        },
    ],
}

PAPER_LABS: dict[int, TemplateContent] = {
    n: TemplateContent.model_validate(raw) for n, raw in ((1, LAB1), (2, LAB2), (3, LAB3))
}
"""The paper's forms by lab number, validated when the module loads."""
