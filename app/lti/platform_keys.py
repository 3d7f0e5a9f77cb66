"""The platforms' public keys, fetched from their JWKS URLs and cached (PyJWT's client)."""

from __future__ import annotations

import threading

import jwt
from jwt import PyJWKClient, PyJWKClientConnectionError, PyJWKClientError

from app.lti.refusal import LaunchRefused

CACHE_S = 300
"""How long a platform's key set is trusted before it is fetched again [s]; a key id not in
the cached set makes the client fetch it at once (a platform that rotated its keys)."""
FETCH_TIMEOUT_S = 5

_clients: dict[str, PyJWKClient] = {}
_lock = threading.Lock()


def _client(jwks_url: str) -> PyJWKClient:
    with _lock:
        client = _clients.get(jwks_url)
        if client is None:
            client = PyJWKClient(
                jwks_url, cache_jwk_set=True, lifespan=CACHE_S, timeout=FETCH_TIMEOUT_S
            )
            _clients[jwks_url] = client
        return client


def signing_key(jwks_url: str, kid: str) -> jwt.PyJWK:
    """The platform's key ``kid`` from ``jwks_url``; ``LaunchRefused`` when the key set cannot
    be fetched or holds no such key."""
    try:
        return _client(jwks_url).get_signing_key(kid)
    except PyJWKClientConnectionError as err:
        raise LaunchRefused(
            "nxtlab could not fetch the LMS's public keys.",
            "Check the platform's JWKS URL (Moodle: Public keyset URL) in nxtlab's LTI page, "
            "and that nxtlab's server can reach it.",
            detail=f"GET {jwks_url}: {err}",
            status=502,
        ) from err
    except (PyJWKClientError, jwt.PyJWTError, ValueError) as err:  # no such kid, or no key set
        raise LaunchRefused(
            "The LMS signed the launch with a key nxtlab does not find among its public keys.",
            "Check the platform's JWKS URL in nxtlab's LTI page: it must be the key set of the "
            "LMS that sends the launches.",
            detail=f"kid {kid!r} not in {jwks_url}: {err}",
        ) from err
