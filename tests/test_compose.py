"""docker-compose.yml (Docker cannot run here): its structure, what its services connect to, and
the CLI commands they run, against the real ``nxtlab`` parser and the nginx site it mounts."""

from __future__ import annotations

import argparse
import re
import shlex
from pathlib import Path
from typing import Any

import pytest
import yaml
from sqlalchemy.engine import make_url

from app.cli import build_parser
from tests.support.nginx import upstream_servers

ROOT = Path(__file__).resolve().parents[1]
NGINX_SITE_DIR = "/etc/nginx/conf.d/"
CONDITIONS = {"service_started", "service_healthy", "service_completed_successfully"}


def _compose() -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    return data


def _services() -> dict[str, Any]:
    services: dict[str, Any] = _compose()["services"]
    return services


def _nxtlab_commands(command: list[str] | str) -> list[list[str]]:
    """The argument lists of every ``nxtlab …`` a service's command runs (also within
    ``sh -c "… && exec nxtlab …"``)."""
    text = command if isinstance(command, str) else shlex.join(command)
    if isinstance(command, list) and command[:2] == ["sh", "-c"]:
        text = command[2]
    found = []
    for part in (p.strip() for p in text.replace("&&", ";").split(";")):
        words = shlex.split(part)
        if words and words[0] == "exec":
            words = words[1:]
        if words and words[0] == "nxtlab":
            found.append(words[1:])
    return found


def _parsed(name: str) -> list[argparse.Namespace]:
    """Service ``name``'s ``nxtlab`` commands as the real CLI parser reads them."""
    parser = build_parser()
    parsed = []
    for argv in _nxtlab_commands(_services()[name].get("command", [])):
        try:
            parsed.append(parser.parse_args(argv))
        except SystemExit:
            pytest.fail(f"{name} runs `nxtlab {shlex.join(argv)}`, which the CLI refuses")
    return parsed


def _running(command: str, *more: str) -> list[str]:
    """The services that run ``nxtlab COMMAND …`` (``db upgrade``: ``"db", "upgrade"``)."""
    wanted = [command, *more]
    found = []
    for name, service in _services().items():
        argvs = _nxtlab_commands(service.get("command", []))
        if any(argv[: len(wanted)] == wanted for argv in argvs):
            found.append(name)
    return found


def _depends_on(service: dict[str, Any]) -> dict[str, str]:
    """A service's dependencies and the condition each waits for (a list means "started")."""
    depends = service.get("depends_on", {})
    if isinstance(depends, list):
        return dict.fromkeys(depends, "service_started")
    return {name: spec.get("condition", "service_started") for name, spec in depends.items()}


def _image_service(image: str) -> str:
    """The one service running the official ``image`` (``postgres``, ``redis``, ``nginx``)."""
    names = [n for n, s in _services().items() if s.get("image", "").startswith(f"{image}:")]
    assert len(names) == 1, f"services running {image}: {names}"
    return names[0]


def _servers() -> list[str]:
    return _running("serve")


def _site() -> Path:
    """The nginx site the nginx service mounts into its conf.d."""
    volumes: list[str] = _services()[_image_service("nginx")].get("volumes", [])
    mounts = [volume.split(":") for volume in volumes]
    sites = [source for source, target, *_ in mounts if target.startswith(NGINX_SITE_DIR)]
    assert len(sites) == 1, f"nginx mounts {sites} into {NGINX_SITE_DIR}"
    return ROOT / sites[0]


def test_every_dependency_is_a_service_and_its_condition_is_known() -> None:
    """``depends_on`` names services of the file, with conditions compose knows; one waited
    for with ``service_healthy`` has a healthcheck, or would never be healthy."""
    services = _services()
    for name, service in services.items():
        for dependency, condition in _depends_on(service).items():
            assert dependency in services, f"{name} depends on a missing {dependency}"
            assert condition in CONDITIONS, f"{name}: {condition}"
            if condition == "service_healthy":
                assert "healthcheck" in services[dependency], f"{dependency} has no healthcheck"


def test_every_nxtlab_command_parses_with_the_real_cli() -> None:
    """Every ``nxtlab …`` a service runs is accepted by ``app.cli``'s parser."""
    commands = [args.command for name in _services() for args in _parsed(name)]
    assert sorted(set(commands)) == ["agent", "db", "seed", "serve"]


def test_three_servers_on_postgresql_and_redis_of_the_file() -> None:
    """Three server services, each listening on every address, on the PostgreSQL and the Redis
    services of the file (their hosts and ports), in production with Secure cookies."""
    servers, postgres, redis = _servers(), _image_service("postgres"), _image_service("redis")
    assert len(servers) == 3
    for name in servers:
        env = _services()[name]["environment"]
        database, bus = make_url(env["NXTLAB_DATABASE_URL"]), make_url(env["NXTLAB_REDIS_URL"])
        assert database.drivername == "postgresql+psycopg"
        assert (database.host, database.port) == (postgres, 5432)
        assert (bus.drivername, bus.host, bus.port) == ("redis", redis, 6379)
        assert _depends_on(_services()[name]).items() >= {
            (postgres, "service_healthy"),
            (redis, "service_healthy"),
        }
        (serve,) = _parsed(name)
        assert serve.host == "0.0.0.0"  # noqa: S104 - reached by nginx from its own container


def test_one_service_migrates_and_every_server_waits_for_it() -> None:
    """Exactly one service runs ``nxtlab db upgrade``, a one-shot that is no server (three
    migrating at once would race); every server and the stations start once it has succeeded."""
    (migrate,) = _running("db", "upgrade")
    assert migrate not in _servers()
    assert _nxtlab_commands(_services()[migrate]["command"]) == [["db", "upgrade"]]
    assert _services()[migrate].get("restart", "no") == "no"
    assert _depends_on(_services()[migrate]) == {_image_service("postgres"): "service_healthy"}
    for name in [*_servers(), *_running("seed")]:
        assert _depends_on(_services()[name])[migrate] == "service_completed_successfully", name


def test_nginx_upstream_names_exactly_the_servers_and_their_port() -> None:
    """The site nginx mounts (as the image's default site) lists each server service once, at the
    port its ``nxtlab serve`` listens on; nginx starts once they are healthy."""
    nginx = _services()[_image_service("nginx")]
    assert "alpine" not in nginx["image"]  # the official Debian-based image
    expected = sorted(f"{name}:{_parsed(name)[0].port}" for name in _servers())
    site = _site()
    assert sorted(upstream_servers(site.read_text())) == expected
    assert site.parent == ROOT / "deploy" / "nginx"
    assert any(v.endswith(f"{NGINX_SITE_DIR}default.conf:ro") for v in nginx["volumes"])
    assert _depends_on(nginx) == dict.fromkeys(_servers(), "service_healthy")


def test_only_nginx_publishes_a_port() -> None:
    """Browsers and agents come in through nginx's port 80; the servers, which trust the
    forwarded headers of whoever reaches them, publish none."""
    nginx = _image_service("nginx")
    published = {name: s["ports"] for name, s in _services().items() if s.get("ports")}
    assert published == {nginx: ["8000:80"]}
    assert re.search(r"(?m)^\s*listen 80;", _site().read_text())
    for name in _servers():
        assert _services()[name]["environment"]["FORWARDED_ALLOW_IPS"] == "*"


def test_servers_and_nginx_are_checked_on_healthz() -> None:
    """Each server's healthcheck asks its own /healthz at the port it serves; nginx's asks it
    through the proxy, so a healthy nginx reaches a server."""
    for name in _servers():
        check = " ".join(_services()[name]["healthcheck"]["test"])
        assert f"http://127.0.0.1:{_parsed(name)[0].port}/healthz" in check, name
    nginx_check = _services()[_image_service("nginx")]["healthcheck"]["test"]
    assert nginx_check[:2] == ["CMD", "curl"] and nginx_check[-1] == "http://127.0.0.1/healthz"


def test_the_demo_stations_connect_through_nginx() -> None:
    """The demo's stations (profile ``demo``) seed the course, then run their agents against
    nginx, once it is healthy: each may land on any server."""
    (stations,) = _running("agent")
    nginx = _image_service("nginx")
    agent = _parsed(stations)[-1]
    assert _services()[stations]["profiles"] == ["demo"]
    assert agent.server == f"ws://{nginx}:80"
    assert _depends_on(_services()[stations])[nginx] == "service_healthy"


def test_production_creates_no_demo_logins() -> None:
    """``nxtlab seed`` (instructor/instructor and the students) runs only in the demo profile."""
    for name in _running("seed"):
        assert _services()[name].get("profiles") == ["demo"], name
    default = [name for name, service in _services().items() if not service.get("profiles")]
    assert not set(_running("seed")) & set(default)


def test_production_cookies_are_secure_and_the_secret_is_required() -> None:
    """Every nxtlab container runs as production with Secure cookies, on the same secret, which
    must come from the environment or .env (no default in the file)."""
    nxtlab = [name for name, s in _services().items() if "build" in s]
    assert len(nxtlab) == 5
    for name in nxtlab:
        env = _services()[name]["environment"]
        assert env["NXTLAB_ENVIRONMENT"] == "production"
        assert str(env["NXTLAB_SECURE_COOKIES"]).lower() == "true"
        assert re.fullmatch(r"\$\{NXTLAB_SECRET_KEY:\?[^}]+\}", env["NXTLAB_SECRET_KEY"])
    assert len({_services()[name]["environment"]["NXTLAB_SECRET_KEY"] for name in nxtlab}) == 1
