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
                "Run the three experiments of Fig. 11 with the pulse input: γ = 10; γ = 0.84; "
                "and K = [0, 0, 0] (output feedback only) with γ = 10.",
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
                num("kp_continuous", "kp from eq. (4)", "", 7.194245, 0.02),
                num("k2_continuous", "k2 from eq. (4)", "", 2400.0, 0.02),
                num("kp_discrete", "kp from eq. (6) at Ts = 10 ms", "", 6.477038, 0.02),
                choice(
                    "gamma10",
                    "With γ = 10 (state and output feedback) the response…",
                    opts(
                        ("designed", "has a damping ratio close to 0.5, as designed"),
                        ("critical", "is critically damped, with no overshoot"),
                        ("unstable", "is unstable"),
                    ),
                    "designed",
                ),
                choice(
                    "gamma084",
                    "With small γ (0.84) the estimate…",
                    opts(
                        (
                            "degraded",
                            "degrades: the response rings and loses margin, "
                            "and may become unstable",
                        ),
                        ("same", "is as good as with γ = 10"),
                        ("better", "improves the response"),
                    ),
                    "degraded",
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
                    "Small γ degrades the estimate (slow estimator poles, less margin; it may "
                    "destabilize the loop). Certain modelling errors can be taken care of by "
                    "an estimator with large γ: observer poles must be chosen far to the left "
                    "of the imaginary axis so that the estimate converges quickly.",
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
