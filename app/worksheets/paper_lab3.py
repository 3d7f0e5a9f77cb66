"""The paper's Lab 3 form (Section III-C): state feedback, estimator, Fig. 11."""

from __future__ import annotations

from typing import Any

from app.worksheets.paper_items import choice, num, opts, text

LAB3: dict[str, Any] = {
    "title": "Lab 3 — state-space control and estimator design",
    "intro": "Place the closed-loop poles of your Lab 1 model with state feedback, estimate the "
    "state with an estimator, and compare state feedback with output feedback on the motor.",
    "sections": [
        {
            "kind": "instruction",
            "title": "Instruction",
            "steps": [
                "Write your Lab 1 model as a state model in control canonical form (F, G, H).",
                "With (ζ̄, ω̄n, p) = (0.5, 40, 60) compute K and kp by eq. (4) (continuous), then "
                "K and kp by eq. (6) for the discrete model at Ts = 10 ms.",
                "Design the estimator so that the estimate error decays γ = 10 times faster "
                "than the state (L by Ackermann's formula).",
                "Run the three experiments of Fig. 11 with the page's 10° pulse: γ = 10; "
                "γ = 0.84; and K = [0, 0, 0] (output feedback only). The paper used 90°: its "
                "feed-forward then asks for kp·90 ≈ 583 power units at each edge, the motor gets "
                "at most 100, and the saturated run hides the design (2–4 % overshoot instead "
                "of 12 %). Steps up to 100/kp stay linear (15.4° on the paper's model); the page "
                "says so for yours.",
                "The γ experiment: with the page's factor 0.5 on the model's k (a model that "
                "says the motor is half as strong as it is), run γ = 10 and γ = 0.84 and "
                "compare them; note both designs' gain margins.",
            ],
            "questions": [
                {
                    "kind": "run",
                    "key": "experiment_runs",
                    "max_items": 3,
                    "prompt": "Attach your three runs (γ = 10, γ = 0.84, K = 0).",
                    "controller_kinds": ["state_space"],
                },
                {
                    "kind": "run",
                    "key": "gamma_runs",
                    "max_items": 2,
                    "prompt": "Attach your two runs of the γ experiment (model k × 0.5; γ = 10 "
                    "and γ = 0.84).",
                    "controller_kinds": ["state_space"],
                },
                {
                    "kind": "plot",
                    "key": "gamma10_plot",
                    "prompt": "Attach the plot of the run with γ = 10 (Fig. 11(a)).",
                    "controller_kinds": ["state_space"],
                },
            ],
        },
        {
            "kind": "observation",
            "title": "Observation",
            "questions": [
                num(
                    "kp_continuous",
                    "kp from eq. (4)",
                    "",
                    7.194245,
                    0.02,
                    truth="model.lab3_kp_continuous",
                    help="for your team's model (the paper's 7.19 is for its k = 8.34, ωn = 40)",
                ),
                num(
                    "k2_continuous",
                    "k2 from eq. (4)",
                    "",
                    2400.0,
                    0.02,
                    truth="model.lab3_k2_continuous",
                    help="for your team's model: ω̄n² + 2·ζ̄·ω̄n·p − ωn² (the paper's 2400 is "
                    "for its ωn = 40)",
                ),
                num(
                    "kp_discrete",
                    "kp from eq. (6) at Ts = 10 ms",
                    "",
                    6.477038,
                    0.02,
                    truth="model.lab3_kp_10ms",
                    help="for your team's model (the paper's 6.48 is for its motor)",
                ),
                {
                    **choice(
                        "gamma10",
                        "With γ = 10 (state and output feedback) the response to the 10° pulse…",
                        opts(
                            (
                                "designed",
                                "follows it with a small overshoot, at most 2°: the design's 12 % "
                                "(1.2°), read with the encoder's 1° steps",
                            ),
                            ("rings", "overshoots far more and rings for several periods"),
                            ("unstable", "is unstable"),
                        ),
                        "designed",
                    ),
                    "help": "The paper reads a damping close to 0.5 off its 90° run. On a linear "
                    "10° step the design (ζ̄ = 0.5 and the third pole at 60 rad/s) overshoots "
                    "12 %, about 1°, which the 1° encoder shows as 0, 1 or 2°. The paper's 90° "
                    "saturates the power and overshoots only 2–4 %.",
                },
                {
                    **choice(
                        "gamma084",
                        "With the slow estimator (γ = 0.84) on the same model, the response…",
                        opts(
                            (
                                "same",
                                "looks like the one with γ = 10: the estimation error starts at "
                                "zero and stays there",
                            ),
                            (
                                "degraded",
                                "degrades: it rings and loses margin, and may become unstable",
                            ),
                            ("better", "is better than with γ = 10"),
                        ),
                        "same",
                    ),
                    "help": "The paper's Fig. 11(b) shows a degraded response. With the model "
                    "used for the design the separation principle holds: the response to r does "
                    "not depend on γ, and the estimator's poles are stable for any γ > 0. The "
                    "paper's degradation comes from something outside its model, a model error: "
                    "the γ experiment adds one on purpose.",
                },
                num(
                    "gm_gamma10",
                    "Gain margin of the γ = 10 design",
                    "",
                    2.97,
                    0.02,
                    truth="model.lab3_gain_margin_gamma_10",
                    help="for your team's model, as the page shows it (the paper's model, "
                    "ζ = 1 and ωn = 40, gives 2.97 for any k: K, kp and L scale with 1/k)",
                ),
                num(
                    "gm_gamma084",
                    "Gain margin of the γ = 0.84 design",
                    "",
                    2.30,
                    0.02,
                    truth="model.lab3_gain_margin_gamma_0.84",
                    help="for your team's model (the paper's model gives 2.30)",
                ),
                choice(
                    "gamma_mistuned",
                    "Designed for k × 0.5 (the motor twice as strong as the model), the run "
                    "with γ = 0.84, against the one with γ = 10…",
                    opts(
                        (
                            "worse",
                            "overshoots more and rings longer: its smaller gain margin is used "
                            "up first",
                        ),
                        ("same", "looks the same"),
                        ("better", "overshoots less"),
                    ),
                    "worse",
                ),
                num(
                    "gm_left_gamma084",
                    "Gain margin left on the motor with γ = 0.84 (the design's × 0.5: the loop "
                    "gain is twice the design's)",
                    "",
                    1.15,
                    0.02,
                    truth="model.lab3_gain_margin_left_gamma_0.84_k_x0.5",
                    help="for your team's model: half the γ = 0.84 design's gain margin (the "
                    "paper's model: 2.30 × 0.5 = 1.15)",
                ),
                choice(
                    "output_only",
                    "With output feedback only (K = 0) the objectives are…",
                    opts(
                        ("missed", "not met: the response rings or limit-cycles"),
                        ("met", "met as well as with state feedback"),
                    ),
                    "missed",
                ),
            ],
        },
        {
            "kind": "conclusion",
            "title": "Conclusion",
            "questions": [
                choice(
                    "which_better",
                    "Which controller does better?",
                    opts(
                        ("state", "State feedback plus output feedback, u = −K·x̂ + kp·e"),
                        ("output", "Output feedback only, u = kp·e"),
                        ("same", "Neither"),
                    ),
                    "state",
                ),
                text(
                    "why_state",
                    "Why does state feedback outperform output feedback?",
                    "State feedback outperforms output feedback: it has more control "
                    "parameters (K and kp), so it places all the closed-loop poles, while kp "
                    "alone cannot (the output-only loop has a gain margin of about 1.08).",
                ),
                text(
                    "about_gamma",
                    "What does γ do to the estimator and the loop?",
                    "On the model used for the design γ changes nothing in the response to "
                    "r: the estimation error starts at zero and stays there (separation), and "
                    "the estimator's poles are stable for any γ > 0. γ matters when the model "
                    "is wrong: the estimator is part of the loop, and the slow one (γ = 0.84) "
                    "leaves a smaller gain margin (on the paper's model 2.30 against 2.97). "
                    "With the motor twice as strong as the model only half of it is left "
                    "(1.15 against 1.48), so the "
                    "slow estimator overshoots and rings more. A large γ buys margin, but its "
                    "poles pass Nyquist at 10 ms and the 1° encoder steps make u chatter.",
                ),
                text(
                    "steady_error",
                    "Why can the motor keep a steady-state error although K "
                    "and kp were designed to remove it?",
                    "At low power the motor shudders or does not move (friction, dead zone): a "
                    "small error gives a u too small to move it. A design with a larger kp "
                    "helps.",
                    points=1.0,
                ),
            ],
        },
    ],
}
