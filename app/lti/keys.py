"""The tool's RSA key pairs (made on first use, kept in the database, rotatable) and their
public half as a JSON Web Key Set."""

from __future__ import annotations

import json
import secrets
from datetime import timedelta
from typing import Any

from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric import rsa
from jwt.algorithms import RSAAlgorithm
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.lti.models import LtiToolKey

KEY_BITS = 2048
RETIRED_KEYS_PUBLISHED = timedelta(days=7)
"""How long a rotated-out key stays in the JWKS (platforms cache key sets for hours)."""


def _new_key() -> LtiToolKey:
    private = rsa.generate_private_key(public_exponent=65537, key_size=KEY_BITS)
    pem = private.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    return LtiToolKey(kid=secrets.token_urlsafe(16), private_pem=pem.decode())


def current_key(db: Session) -> LtiToolKey:
    """The key the tool signs with: the newest unretired one, made now if there is none (the
    caller commits)."""
    query = select(LtiToolKey).where(LtiToolKey.retired_at.is_(None)).order_by(LtiToolKey.id.desc())
    key = db.scalars(query).first()
    if key is None:
        key = _new_key()
        db.add(key)
        db.flush()
    return key


def rotate(db: Session) -> LtiToolKey:
    """Retire every current key and make a new one (the caller commits); the retired ones stay
    published for :data:`RETIRED_KEYS_PUBLISHED`."""
    now = utcnow()
    for key in db.scalars(select(LtiToolKey).where(LtiToolKey.retired_at.is_(None))):
        key.retired_at = now
    key = _new_key()
    db.add(key)
    db.flush()
    return key


def public_jwk(key: LtiToolKey) -> dict[str, Any]:
    """The public half of ``key`` as a JWK (``kid``, ``alg`` RS256, ``use`` sig)."""
    private = serialization.load_pem_private_key(key.private_pem.encode(), password=None)
    assert isinstance(private, rsa.RSAPrivateKey)
    jwk: dict[str, Any] = json.loads(RSAAlgorithm.to_jwk(private.public_key()))
    return {**jwk, "kid": key.kid, "alg": "RS256", "use": "sig"}


def jwks(db: Session) -> dict[str, list[dict[str, Any]]]:
    """The key set the JWKS endpoint serves: the current key (made if need be) and the keys
    retired within :data:`RETIRED_KEYS_PUBLISHED`, newest first."""
    current_key(db)
    since = utcnow() - RETIRED_KEYS_PUBLISHED
    query = (
        select(LtiToolKey)
        .where(LtiToolKey.retired_at.is_(None) | (LtiToolKey.retired_at > since))
        .order_by(LtiToolKey.id.desc())
    )
    return {"keys": [public_jwk(key) for key in db.scalars(query)]}
