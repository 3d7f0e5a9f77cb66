"""Password hashing (argon2), opaque tokens (stored as SHA-256), CSRF tokens and the
development session secret."""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import os
import secrets
import threading
from dataclasses import dataclass
from pathlib import Path

from argon2 import PasswordHasher, extract_parameters
from argon2.exceptions import InvalidHashError, VerificationError


@dataclass(frozen=True)
class HashCost:
    """An argon2id cost: passes and memory [KiB]."""

    time_cost: int
    memory_kib: int


LOGIN_COST = HashCost(time_cost=3, memory_kib=64 * 1024)
"""The default for passwords people choose (argon2-cffi's RFC 9106 low-memory profile)."""
GENERATED_COST = HashCost(time_cost=2, memory_kib=19 * 1024)
"""Passwords the server generates (class-list imports, resets) are random with ~60 bits of
entropy: OWASP's lighter argon2id profile is ample for them and 6x faster, so a class of 120 is
imported in about a second. The owner's first login rehashes with the login cost."""
_UNAMBIGUOUS_LETTERS = "abcdefghjkmnpqrstuvwxyz23456789"  # no 0/o, 1/l/i to misread on paper
# Each argon2 hash holds its memory cost while it runs: a class logging in at once must not
# multiply that by the worker-thread count.
_HASH_SLOTS = threading.BoundedSemaphore(4)


class _Hashers:
    """The login and generated-password hashers for one login cost, and a dummy hash at each
    cost (made once, on first use) for failed logins to verify against."""

    def __init__(self, login: HashCost) -> None:
        generated = HashCost(
            min(login.time_cost, GENERATED_COST.time_cost),
            min(login.memory_kib, GENERATED_COST.memory_kib),
        )
        self.costs = (login, generated)
        self.login, self.generated = (
            PasswordHasher(time_cost=c.time_cost, memory_cost=c.memory_kib, parallelism=1)
            for c in self.costs
        )
        self._dummies: tuple[str, str] | None = None

    @property
    def dummies(self) -> tuple[str, str]:
        """A login-cost and a generated-cost hash that no password the user sends matches."""
        if self._dummies is None:
            pepper = secrets.token_urlsafe(16)
            self._dummies = (self.login.hash(pepper), self.generated.hash(pepper))
        return self._dummies


_hashers = _Hashers(LOGIN_COST)


def configure_password_hashing(cost: HashCost) -> None:
    """Hash new login passwords with ``cost`` from now on in this process (settings
    ``password_hash_time_cost`` / ``password_hash_memory_kib``); hashes made with another cost
    still verify and are rehashed at their owner's next login."""
    global _hashers
    if (_hashers.login.time_cost, _hashers.login.memory_cost) != (cost.time_cost, cost.memory_kib):
        _hashers = _Hashers(cost)


def hash_password(password: str) -> str:
    """An argon2id hash of ``password``."""
    with _HASH_SLOTS:
        return _hashers.login.hash(password)


def hash_generated_password(password: str) -> str:
    """An argon2id hash of a password from :func:`new_password` (the lighter profile)."""
    with _HASH_SLOTS:
        return _hashers.generated.hash(password)


def needs_rehash(password_hash: str) -> bool:
    """True when ``password_hash`` was made with other parameters than :func:`hash_password`'s."""
    try:
        return _hashers.login.check_needs_rehash(password_hash)
    except InvalidHashError:
        return False


def new_password() -> str:
    """A random password to hand out, e.g. ``k7mp-x3qa-9hte`` (12 letters, ~59 bits)."""
    letters = [secrets.choice(_UNAMBIGUOUS_LETTERS) for _ in range(12)]
    return "-".join("".join(letters[i : i + 4]) for i in (0, 4, 8))


def verify_password(password_hash: str | None, password: str) -> bool:
    """True when ``password`` matches ``password_hash`` (``None``: an unknown user).

    A failure always costs one verification at the login cost and one at the generated cost,
    whatever the account (unknown, a chosen password, a printed initial one): dummy hashes make
    up what the account's own hash did not spend, so timing cannot tell the kinds apart.
    """
    if password_hash is not None and _verify(password_hash, password):
        return True
    owed = list(zip(_hashers.costs, _hashers.dummies, strict=True))
    spent = next((o for o in owed if o[0] == _cost_of(password_hash)), None)
    for _cost, dummy in (o for o in owed if o is not spent):
        _verify(dummy, password)
    return False


def _verify(password_hash: str, password: str) -> bool:
    try:
        with _HASH_SLOTS:
            return _hashers.login.verify(password_hash, password)
    except (VerificationError, InvalidHashError):
        return False


def _cost_of(password_hash: str | None) -> HashCost | None:
    try:
        params = extract_parameters(password_hash or "")
    except InvalidHashError:
        return None
    return HashCost(params.time_cost, params.memory_cost)


def new_token(prefix: str) -> tuple[str, str]:
    """A fresh secret token ``prefix_…`` and the SHA-256 hex digest to store."""
    token = f"{prefix}_{secrets.token_urlsafe(32)}"
    return token, hash_token(token)


def hash_token(token: str) -> str:
    """SHA-256 hex of a high-entropy token (a slow hash is not needed for random secrets)."""
    return hashlib.sha256(token.encode()).hexdigest()


def new_csrf_token() -> str:
    """A random per-session CSRF token."""
    return secrets.token_urlsafe(24)


def csrf_matches(expected: str | None, given: str | None) -> bool:
    """Constant-time comparison of the session's CSRF token with the one a request carries."""
    return bool(expected and given) and hmac.compare_digest(str(expected), str(given))


def load_or_create_secret(path: Path) -> str:
    """The secret kept in ``path``, made (random, 43 characters, owner-only file) on first use.

    Several processes starting at once agree: the file appears complete or not at all (written
    aside, then linked into place, so the first link wins). Raises ``ValueError`` when the file
    holds less than 32 characters.
    """
    with contextlib.suppress(FileNotFoundError):
        return _usable_secret(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    aside = path.with_name(f".{path.name}.{secrets.token_hex(8)}")
    fd = os.open(aside, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as handle:
        handle.write(secrets.token_urlsafe(32) + "\n")
    try:
        os.link(aside, path)
    except FileExistsError:
        pass  # another process made it first: use theirs
    finally:
        aside.unlink()
    return _usable_secret(path)


def _usable_secret(path: Path) -> str:
    secret = path.read_text().strip()
    if len(secret) < 32:
        raise ValueError(f"{path} holds no usable secret (under 32 characters): delete it")
    return secret
