"""The README's script example works as printed, against the demo as ``make run`` serves it."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

from tests.support.live import LiveServer

README = Path(__file__).resolve().parents[1] / "README.md"


def _script_example() -> str:
    section = README.read_text().split("## Scripting the API", 1)[1]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match is not None, "the README lost its script example"
    return match.group(1)


def test_readme_script_runs_the_pulse_and_prints_the_model_angle(live_server: LiveServer) -> None:
    """The example queues the Lab 1 pulse, waits, and prints the final angle the comment says:
    two pulses of the paper's 417° each (k = 8.34 by the area method)."""
    code = _script_example().replace('"http://127.0.0.1:8000"', repr(live_server.base_url))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(README), "exec"), {})  # noqa: S102 - our own README
    status, angle = out.getvalue().split()
    assert status == "completed"
    printed = re.search(r"about (\d+) degrees", code)
    assert printed is not None
    assert abs(float(angle) - float(printed.group(1))) <= 2
    assert abs(float(angle) - 2 * 417) < 8
