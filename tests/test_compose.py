"""docker-compose.yml (Docker cannot run here): its structure and the CLI commands it calls."""

from __future__ import annotations

import re
import shlex
from pathlib import Path
from typing import Any

import yaml

from app.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]


def _compose() -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    return data


def _nxtlab_commands(command: list[str] | str) -> list[list[str]]:
    text = command if isinstance(command, str) else shlex.join(command)
    if isinstance(command, list) and command[:2] == ["sh", "-c"]:
        text = command[2]
    parts = [p.strip() for p in text.replace("&&", ";").split(";")]
    found = []
    for part in parts:
        words = shlex.split(part)
        if words and words[0] == "exec":
            words = words[1:]
        if words and words[0] == "nxtlab":
            found.append(words[1:])
    return found


def test_compose_runs_postgres_server_and_stations() -> None:
    """PostgreSQL, the server and the simulated stations, started in dependency order."""
    services = _compose()["services"]
    assert set(services) == {"postgres", "server", "stations"}
    assert services["postgres"]["image"].startswith("postgres:")
    assert services["server"]["depends_on"]["postgres"]["condition"] == "service_healthy"
    assert services["stations"]["depends_on"]["server"]["condition"] == "service_healthy"
    for name in ("server", "stations"):
        url = services[name]["environment"]["NXTLAB_DATABASE_URL"]
        assert url.startswith("postgresql+psycopg://") and "@postgres:5432/" in url


def test_compose_commands_exist_in_the_cli() -> None:
    """Every ``nxtlab …`` the compose file runs parses with the real CLI parser."""
    parser = build_parser()
    seen = []
    for service in _compose()["services"].values():
        for argv in _nxtlab_commands(service.get("command", [])):
            parser.parse_args(argv)
            seen.append(argv[0])
    assert seen == ["db", "serve", "seed", "agent"]


def test_the_server_migrates_before_serving() -> None:
    """The server container applies migrations on start, then serves."""
    command = _compose()["services"]["server"]["command"]
    assert [argv[0] for argv in _nxtlab_commands(command)] == ["db", "serve"]
    assert _nxtlab_commands(command)[0] == ["db", "upgrade"]


def _default_services() -> dict[str, Any]:
    """The services ``docker compose up`` starts without ``--profile``."""
    services: dict[str, Any] = _compose()["services"]
    return {name: s for name, s in services.items() if not s.get("profiles")}


def test_production_creates_no_demo_logins() -> None:
    """``nxtlab seed`` (instructor/instructor and the students) runs only in the demo profile."""
    for name, service in _compose()["services"].items():
        if any(argv[0] == "seed" for argv in _nxtlab_commands(service.get("command", []))):
            assert service.get("profiles") == ["demo"], name
    for name, service in _default_services().items():
        assert "seed" not in {argv[0] for argv in _nxtlab_commands(service.get("command", []))}
        assert name in {"postgres", "server"}


def test_production_cookies_are_secure_and_the_secret_is_required() -> None:
    """Every nxtlab container runs as production with Secure cookies and a secret that must come
    from the environment or .env (no default in the file)."""
    services = _compose()["services"]
    for name in ("server", "stations"):
        env = services[name]["environment"]
        assert env["NXTLAB_ENVIRONMENT"] == "production"
        assert str(env["NXTLAB_SECURE_COOKIES"]).lower() == "true"
        assert re.fullmatch(r"\$\{NXTLAB_SECRET_KEY:\?[^}]+\}", env["NXTLAB_SECRET_KEY"])
