"""Server settings from ``NXTLAB_*`` environment variables and ``.env``."""

from __future__ import annotations

import os
import socket
from functools import lru_cache
from pathlib import Path
from typing import Literal, Self

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from app.core.limits import DEFAULT_MAX_BODY_BYTES
from app.core.security import HashCost, load_or_create_secret
from hardware.nxt.runner.protocol import MAX_SAMPLES as RUNNER_MAX_SAMPLES

PUBLISHED_SECRET = "change-me-development-only"  # noqa: S105 - once the default, now refused
OWASP_MIN_MEMORY_KIB = 19 * 1024
NEED_POSTGRESQL = (
    "several processes need PostgreSQL (NXTLAB_DATABASE_URL=postgresql+psycopg://…): an SQLite "
    "file is one process's database"
)
NEED_REDIS = (
    "several processes share their live data over Redis: set NXTLAB_REDIS_URL "
    "(e.g. redis://host:6379/0)"
)


class Settings(BaseSettings):
    """Everything configurable about a server process.

    ``secret_key`` signs session cookies: required outside ``development``; in development an
    unset one is generated on first start and kept in ``var_dir/secret_key``.
    """

    model_config = SettingsConfigDict(env_prefix="NXTLAB_", env_file=".env", extra="ignore")

    environment: Literal["development", "test", "production"] = "development"
    database_url: str = Field(default_factory=lambda: f"sqlite:///{Path('var/nxtlab.db')}")
    secret_key: str | None = None
    host: str = "127.0.0.1"
    port: int = 8000
    session_max_age_s: int = 14 * 24 * 3600
    secure_cookies: bool = False
    agent_heartbeat_s: float = 2.0
    agent_timeout_s: float = 10.0
    max_duration_s: float = 120.0
    min_ts_ms: int = 1
    max_ts_ms: int = 1000
    run_grace_s: float = 30.0
    assign_timeout_s: float = 15.0
    identify_timeout_s: float = Field(default=3.0, gt=0, le=3.0)
    viewer_queue_frames: int = 256
    dispatch_interval_s: float = 1.0
    start_dispatcher: bool = True
    max_team_size: int = Field(default=2, ge=1, le=10)
    team_queue_quota: int = Field(default=20, ge=1)
    """Queued + assigned + running runs one team may have at once (NXTLAB_TEAM_QUEUE_QUOTA)."""
    health_interval_s: float = Field(default=3600.0, ge=0)
    """How often an idle calibrated station gets a health check [s]; 0 disables the checks."""
    health_retry_s: float = Field(default=300.0, gt=0)
    """How soon a station faulted by a health check or a lost connection is checked again [s]."""
    health_tolerance: float = Field(default=0.25, gt=0, lt=1)
    """Largest relative drift of the gain or final angle from the baseline a check accepts."""
    lti_grade_interval_s: float = Field(default=5.0, ge=0)
    """How often the leader posts the LMS grades that are due [s] (NXTLAB_LTI_GRADE_INTERVAL_S;
    app/lti/grades.py); 0 stops the posting."""
    twin_max_concurrent: int = Field(default=2, ge=1, le=64)
    """Simulated-twin runs executing at once on the server; the rest wait queued."""
    twin_realtime: bool = True
    """Pace twin runs in real time (live plots as on a station); False runs them at once."""
    password_hash_time_cost: int = Field(default=3, ge=1, le=20)
    """argon2id passes for login passwords (NXTLAB_PASSWORD_HASH_TIME_COST)."""
    password_hash_memory_kib: int = Field(default=64 * 1024, ge=8, le=4 * 1024 * 1024)
    """argon2id memory for login passwords [KiB]; outside ``test`` at least OWASP's 19 MiB."""
    max_body_bytes: int = Field(default=DEFAULT_MAX_BODY_BYTES, ge=1024)
    """Largest request body of a route without a cap of its own [bytes] (413 beyond it)."""
    allowed_origins: str = ""
    """Other sites whose pages may open the lab's websockets (NXTLAB_ALLOWED_ORIGINS: a
    comma-separated list such as ``https://lms.example.edu``); the lab's own host always may."""
    var_dir: Path = Path("var")
    """Where the server keeps its files (the development secret, ``var/secret_key``)."""
    login_max_failures: int = Field(default=10, ge=1)
    """Failed logins one username may have within ``login_window_s`` before logins for it are
    refused with 429 (NXTLAB_LOGIN_MAX_FAILURES)."""
    login_max_failures_per_ip: int = Field(default=100, ge=1)
    """Failed logins one client address may have within the window, over all usernames; higher
    than the per-account limit because a class may share one NAT address."""
    login_window_s: float = Field(default=900.0, gt=0)
    """How far back failed logins count [s] (NXTLAB_LOGIN_WINDOW_S)."""
    max_run_samples: int = Field(default=RUNNER_MAX_SAMPLES, ge=1, le=200_000)
    """The most samples one run on a station may log (NXTLAB_MAX_RUN_SAMPLES) while no connected
    agent declares its own limit; by default the NXT runner's (hardware/nxt/runner)."""

    redis_url: str | None = None
    """The event bus between server processes (NXTLAB_REDIS_URL, e.g. ``redis://host:6379/0``);
    unset, the bus lives in this one process (SQLite and ``make run`` need nothing more)."""
    redis_prefix: str = Field(default="nxtlab:", min_length=1, max_length=64)
    """Prefix of every Redis key and channel of this lab (NXTLAB_REDIS_PREFIX): one Redis may
    serve several labs."""
    server_id: str | None = Field(default=None, min_length=1, max_length=100)
    """This process's name in the lab (NXTLAB_SERVER_ID), recorded next to the agents it holds
    and shown by ``/healthz``; by default ``host-pid``."""
    db_pool_size: int = Field(default=10, ge=1, le=200)
    db_max_overflow: int = Field(default=20, ge=0, le=200)
    """PostgreSQL connections one process keeps (NXTLAB_DB_POOL_SIZE) and may add at a peak
    (NXTLAB_DB_MAX_OVERFLOW), plus one for the leader election: N processes need N × (both + 1)
    of the server's ``max_connections``."""
    leader_poll_s: float = Field(default=0.5, gt=0, le=10)
    """How often a standby process tries to become the dispatcher leader [s] (a leader that
    dies is replaced within about this long)."""

    @property
    def process_name(self) -> str:
        """``server_id``, or ``host-pid`` of this process."""
        return self.server_id or f"{socket.gethostname()}-{os.getpid()}"

    @model_validator(mode="after")
    def _refuse_redis_on_sqlite(self) -> Self:
        if self.redis_url and self.is_sqlite:
            raise ValueError(
                f"NXTLAB_REDIS_URL is for several server processes, and {NEED_POSTGRESQL}. "
                "Unset NXTLAB_REDIS_URL, or move the database to PostgreSQL."
            )
        return self

    @model_validator(mode="after")
    def _refuse_weak_hashing(self) -> Self:
        if self.environment != "test" and (
            self.password_hash_memory_kib < OWASP_MIN_MEMORY_KIB or self.password_hash_time_cost < 2
        ):
            raise ValueError(
                "password_hash_memory_kib must be at least 19456 and password_hash_time_cost at "
                "least 2 (OWASP's argon2id minimum); lower costs are for the test suite only"
            )
        return self

    @model_validator(mode="after")
    def _refuse_weak_secret(self) -> Self:
        if self.secret_key is None:
            if self.environment != "development":
                raise ValueError(
                    "NXTLAB_SECRET_KEY is required outside development: set a long random value"
                )
            return self
        if self.secret_key == PUBLISHED_SECRET:
            raise ValueError("NXTLAB_SECRET_KEY is the published old default: set a random value")
        if len(self.secret_key) < 32:
            raise ValueError("NXTLAB_SECRET_KEY must be at least 32 characters")
        return self

    def session_secret(self) -> str:
        """The key that signs session cookies: ``secret_key``, or (development only, when unset)
        the random one in ``var_dir/secret_key``, made on first start and reused after."""
        return self.secret_key or load_or_create_secret(self.var_dir / "secret_key")

    def workers_refusal(self, workers: int) -> str | None:
        """Why ``workers`` server processes cannot run together on these settings (one line), or
        None when they can: more than one needs PostgreSQL and Redis."""
        if workers == 1:
            return None
        if self.is_sqlite:
            return f"{NEED_POSTGRESQL}. Serve one process, or move the database to PostgreSQL."
        if not self.redis_url:
            return f"{NEED_REDIS}, or serve one process."
        return None

    @property
    def password_hash_cost(self) -> HashCost:
        """The argon2id cost of login passwords."""
        return HashCost(self.password_hash_time_cost, self.password_hash_memory_kib)

    @property
    def is_sqlite(self) -> bool:
        """True when the database is an embedded SQLite file."""
        return self.database_url.startswith("sqlite")


@lru_cache
def get_settings() -> Settings:
    """The process's settings, built once on first use (never at import time)."""
    return Settings()
