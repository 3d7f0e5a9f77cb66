"""Building the on-brick runner: compiling runner.nxc into the .rxe with the ``nbc`` compiler."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from hardware.nxt.runner.protocol import RUNNER_FILENAME

SOURCE_PATH = Path(__file__).with_name("runner.nxc")


class RunnerBuildError(RuntimeError):
    """The runner could not be compiled (nbc missing or a compile error)."""


def build_runner(out_dir: Path, *, nbc: str | None = None) -> Path:
    """Compile runner.nxc with nbc into ``out_dir/RUNNER_FILENAME`` and return that path.

    ``nbc``: the compiler's name or path (default: ``nbc`` on the PATH).

    Raises :class:`RunnerBuildError` when nbc is not installed (Debian package ``nbc``) or the
    compilation fails (with the compiler's messages).
    """
    compiler = shutil.which(nbc or "nbc")
    if compiler is None:
        raise RunnerBuildError("nbc (NXC compiler) not found: install it with apt-get install nbc")
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / RUNNER_FILENAME
    target.unlink(missing_ok=True)
    cmd = [compiler, "-sm-", "-Z2", f"-O={target}", str(SOURCE_PATH)]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)  # noqa: S603
    if result.returncode != 0 or not target.is_file():
        messages = (result.stdout + result.stderr).strip()
        raise RunnerBuildError(f"nbc failed to compile {SOURCE_PATH.name}:\n{messages}")
    return target


def default_cache_dir() -> Path:
    """Where the compiled runner is cached: ``$XDG_CACHE_HOME/nxtlab/runner`` (or ~/.cache)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "nxtlab" / "runner"


def runner_image(cache_dir: Path | None = None) -> bytes:
    """The runner's .rxe bytes, compiled with nbc into ``cache_dir`` unless a compiled file
    there is at least as new as runner.nxc. Raises :class:`RunnerBuildError`."""
    cache_dir = cache_dir or default_cache_dir()
    cached = cache_dir / RUNNER_FILENAME
    if not cached.is_file() or cached.stat().st_mtime < SOURCE_PATH.stat().st_mtime:
        cached = build_runner(cache_dir)
    return cached.read_bytes()
