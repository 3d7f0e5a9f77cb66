"""Building blocks of the paper's forms: question dictionaries in the template's JSON shape."""

from __future__ import annotations

from typing import Any

YES_NO = [{"key": "yes", "label": "Yes"}, {"key": "no", "label": "No"}]
STABLE = [{"key": "stable", "label": "Stable"}, {"key": "unstable", "label": "Unstable"}]


def num(key: str, prompt: str, unit: str, expected: float, tol: float, **more: Any) -> Any:
    """A number question with a relative tolerance ``tol``."""
    return dict(
        kind="number",
        key=key,
        prompt=prompt,
        unit=unit,
        expected=expected,
        tolerance=tol,
        relative=True,
        **more,
    )


def choice(key: str, prompt: str, options: list[dict[str, str]], expected: str) -> Any:
    """A multiple-choice question; ``expected`` is the correct option's key."""
    return {
        "kind": "choice",
        "key": key,
        "prompt": prompt,
        "options": options,
        "expected": expected,
    }


def opts(*pairs: tuple[str, str]) -> list[dict[str, str]]:
    """Options from (key, label) pairs."""
    return [{"key": k, "label": label} for k, label in pairs]


def text(key: str, prompt: str, model_answer: str, points: float = 2.0) -> Any:
    """A free-text question with the model answer for the grader."""
    return {
        "kind": "text",
        "key": key,
        "prompt": prompt,
        "model_answer": model_answer,
        "points": points,
    }
