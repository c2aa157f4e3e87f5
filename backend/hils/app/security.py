"""Passwords (argon2id via argon2-cffi) and opaque session tokens (only their SHA-256 is stored).

The argon2 cost is set once per process by ``configure_password_hashing`` (``create_app`` calls
it with ``Settings.password_hash_time_cost`` / ``password_hash_memory_kib``; the defaults are
argon2-cffi's recommended 3 passes over 64 MiB). Existing hashes carry their own parameters, so
changing the cost never locks anyone out.
"""

from __future__ import annotations

import hashlib
import secrets

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError

TOKEN_BYTES = 32
GENERATED_PASSWORD_BYTES = 18
_hasher = PasswordHasher()  # argon2id, the library's recommended parameters
_dummy_hash: str | None = None  # verified when the user does not exist: same time either way


def configure_password_hashing(time_cost: int, memory_kib: int) -> None:
    global _hasher, _dummy_hash
    if (_hasher.time_cost, _hasher.memory_cost) != (time_cost, memory_kib):
        _hasher = PasswordHasher(time_cost=time_cost, memory_cost=memory_kib)
        _dummy_hash = None


def _dummy() -> str:
    global _dummy_hash
    if _dummy_hash is None:
        _dummy_hash = _hasher.hash(secrets.token_urlsafe(GENERATED_PASSWORD_BYTES))
    return _dummy_hash


def hash_password(password: str) -> str:
    return _hasher.hash(password.encode("utf-8", "surrogatepass"))


def verify_password(password_hash: str | None, password: str) -> bool:
    """True if ``password`` matches; ``None`` (no such user) still costs one verification."""
    try:
        ok = _hasher.verify(password_hash or _dummy(), password.encode("utf-8", "surrogatepass"))
        return ok and password_hash is not None
    except (VerificationError, InvalidHashError):
        return False


def new_token() -> str:
    """A fresh session token (URL-safe text, 256 random bits)."""
    return secrets.token_urlsafe(TOKEN_BYTES)


def token_sha256(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8", "surrogatepass")).hexdigest()


def generate_password() -> str:
    return secrets.token_urlsafe(GENERATED_PASSWORD_BYTES)
