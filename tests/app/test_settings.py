"""Settings come from NXTLAB_* variables and .env; a default secret only works in development."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from pydantic import ValidationError

from app.core.settings import PUBLISHED_SECRET, Settings


def test_environment_variables_override_defaults(monkeypatch: pytest.MonkeyPatch) -> None:
    """``NXTLAB_DATABASE_URL`` and friends configure the server."""
    monkeypatch.setenv("NXTLAB_DATABASE_URL", "postgresql+psycopg://u@db/nxtlab")
    monkeypatch.setenv("NXTLAB_MAX_DURATION_S", "30")
    settings = Settings()
    assert settings.database_url == "postgresql+psycopg://u@db/nxtlab"
    assert settings.max_duration_s == 30.0


def test_default_database_is_a_sqlite_file_under_var(monkeypatch: pytest.MonkeyPatch) -> None:
    """With nothing configured the server uses ``var/nxtlab.db``."""
    monkeypatch.delenv("NXTLAB_DATABASE_URL", raising=False)
    settings = Settings(_env_file=None)
    assert settings.database_url == "sqlite:///var/nxtlab.db"
    assert settings.is_sqlite


def test_dotenv_file_is_read(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A ``.env`` file in the working directory is honoured."""
    (tmp_path / ".env").write_text("NXTLAB_PORT=9123\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("NXTLAB_PORT", raising=False)
    assert Settings().port == 9123


@pytest.mark.parametrize("environment", ["production", "test"])
def test_default_secret_is_refused_outside_development(environment: str) -> None:
    """A server outside development will not start without a secret or with a short one."""
    with pytest.raises(ValidationError, match="NXTLAB_SECRET_KEY is required"):
        Settings(_env_file=None, environment=environment)
    with pytest.raises(ValidationError, match="32 characters"):
        Settings(environment=environment, secret_key="short")


@pytest.mark.parametrize("environment", ["production", "development"])
@pytest.mark.parametrize(("time_cost", "memory_kib"), [(1, 64 * 1024), (3, 8), (2, 19 * 1024 - 1)])
def test_weak_password_hashing_is_refused_outside_the_tests(
    environment: str, time_cost: int, memory_kib: int
) -> None:
    """The tests' cheap argon2 cost cannot reach a server: below OWASP's minimum is refused."""
    with pytest.raises(ValidationError, match="OWASP"):
        Settings(
            environment=environment,
            secret_key="x" * 40,
            password_hash_time_cost=time_cost,
            password_hash_memory_kib=memory_kib,
        )


def test_the_login_cost_defaults_to_argon2s_recommended_profile() -> None:
    """Without configuration, login passwords cost 3 passes over 64 MiB."""
    settings = Settings(_env_file=None)
    assert (settings.password_hash_time_cost, settings.password_hash_memory_kib) == (3, 65536)


def test_development_makes_its_own_secret(tmp_path: Path) -> None:
    """``make run`` works without configuration: the secret is generated under ``var/``."""
    settings = Settings(_env_file=None, environment="development", var_dir=tmp_path)
    assert settings.secret_key is None
    assert settings.session_secret() == (tmp_path / "secret_key").read_text().strip()


@pytest.mark.parametrize("environment", ["development", "production"])
def test_the_published_old_default_is_refused_everywhere(environment: str) -> None:
    """The constant the old code shipped would let anyone sign cookies."""
    with pytest.raises(ValidationError, match="published"):
        Settings(environment=environment, secret_key=PUBLISHED_SECRET)


def test_importing_the_app_builds_no_settings_or_engine() -> None:
    """``app.main`` (and the workers' ``app.asgi``) can be imported without reading settings or
    opening a database."""
    code = (
        "import app.main, app.cli, app.asgi\n"
        "from app.core.settings import get_settings\n"
        "assert get_settings.cache_info().currsize == 0\n"
        "import sqlalchemy.pool\n"
        "import gc\n"
        "from sqlalchemy import Engine\n"
        "assert not [o for o in gc.get_objects() if isinstance(o, Engine)]\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, result.stderr
