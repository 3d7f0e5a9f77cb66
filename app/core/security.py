"""Password hashing (argon2), opaque tokens (stored as SHA-256) and CSRF tokens."""

from __future__ import annotations

import hashlib
import hmac
import secrets
import threading

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError

_hasher = PasswordHasher()
# Passwords the server generates (class-list imports, resets) are random with ~60 bits of entropy:
# OWASP's lighter argon2id profile (19 MiB, 2 passes) is ample for them and 6x faster, so a class
# of 120 is imported in about a second. The owner's first login rehashes with ``_hasher``.
_generated_hasher = PasswordHasher(time_cost=2, memory_cost=19 * 1024, parallelism=1)
_UNAMBIGUOUS_LETTERS = "abcdefghjkmnpqrstuvwxyz23456789"  # no 0/o, 1/l/i to misread on paper
# Each argon2 hash holds 64 MiB while it runs: a class logging in at once must not multiply that
# by the worker-thread count.
_HASH_SLOTS = threading.BoundedSemaphore(4)
_DUMMY_HASH = _hasher.hash("timing-equaliser")


def hash_password(password: str) -> str:
    """An argon2id hash of ``password``."""
    with _HASH_SLOTS:
        return _hasher.hash(password)


def hash_generated_password(password: str) -> str:
    """An argon2id hash of a password from :func:`new_password` (the lighter profile)."""
    with _HASH_SLOTS:
        return _generated_hasher.hash(password)


def needs_rehash(password_hash: str) -> bool:
    """True when ``password_hash`` was made with weaker parameters than :func:`hash_password`'s."""
    try:
        return _hasher.check_needs_rehash(password_hash)
    except InvalidHashError:
        return False


def new_password() -> str:
    """A random password to hand out, e.g. ``k7mp-x3qa-9hte`` (12 letters, ~59 bits)."""
    letters = [secrets.choice(_UNAMBIGUOUS_LETTERS) for _ in range(12)]
    return "-".join("".join(letters[i : i + 4]) for i in (0, 4, 8))


def verify_password(password_hash: str | None, password: str) -> bool:
    """True when ``password`` matches; takes as long for an unknown user (``None``)."""
    try:
        with _HASH_SLOTS:
            ok = _hasher.verify(password_hash or _DUMMY_HASH, password)
    except (VerificationError, InvalidHashError):
        return False
    return ok and password_hash is not None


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
