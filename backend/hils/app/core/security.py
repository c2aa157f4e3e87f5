"""Passwords (argon2id via argon2-cffi) and opaque session tokens (only their SHA-256 is stored).

The argon2 cost is set once per process by ``configure_password_hashing`` (``create_app`` calls
it with ``Settings.password_hash_time_cost`` / ``password_hash_memory_kib``; the defaults are
argon2-cffi's recommended 3 passes over 64 MiB). Existing hashes carry their own parameters, so
changing the cost never locks anyone out.

Hashing is bounded: at most ``concurrency`` hashes or verifications run at once (default 2;
each argon2 computation holds ``memory_kib`` of memory, 64 MiB by default, and a core for
~0.3 s). A caller that finds no free slot within ``wait_s`` (default 1 s) gets
``PasswordHashingBusy`` (the app answers 503 with ``Retry-After``), so a flood of logins costs
at most ``concurrency`` x 64 MiB and ``concurrency`` cores however many arrive at once.
"""

from __future__ import annotations

import hashlib
import secrets
import threading
from collections.abc import Iterator
from contextlib import contextmanager

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError

TOKEN_BYTES = 32
GENERATED_PASSWORD_BYTES = 18
_hasher = PasswordHasher()  # argon2id, the library's recommended parameters
_dummy_hash: str | None = None  # verified when the user does not exist: same time either way
DEFAULT_HASH_CONCURRENCY = 2
DEFAULT_HASH_WAIT_S = 1.0
_slots = threading.BoundedSemaphore(DEFAULT_HASH_CONCURRENCY)
_slot_count = DEFAULT_HASH_CONCURRENCY
_wait_s = DEFAULT_HASH_WAIT_S


class PasswordHashingBusy(Exception):
    """Every hashing slot stayed taken for ``wait_s``: try again in ``retry_after_s``."""

    def __init__(self, wait_s: float, retry_after_s: int = 1) -> None:
        super().__init__(f"no password hashing slot free within {wait_s:g} s")
        self.retry_after_s = retry_after_s


def configure_password_hashing(
    time_cost: int,
    memory_kib: int,
    concurrency: int = DEFAULT_HASH_CONCURRENCY,
    wait_s: float = DEFAULT_HASH_WAIT_S,
) -> None:
    """The argon2 cost and the hashing bound of this process (``create_app`` calls it)."""
    global _hasher, _dummy_hash, _slots, _slot_count, _wait_s
    if (_hasher.time_cost, _hasher.memory_cost) != (time_cost, memory_kib):
        _hasher = PasswordHasher(time_cost=time_cost, memory_cost=memory_kib)
        _dummy_hash = None
    if concurrency < 1:
        raise ValueError(f"concurrency must be at least 1 (got {concurrency})")
    if concurrency != _slot_count:  # a hash under way releases the semaphore it took
        _slots, _slot_count = threading.BoundedSemaphore(concurrency), concurrency
    _wait_s = wait_s


@contextmanager
def hashing_slot() -> Iterator[None]:
    """Hold one of the hashing slots, or raise ``PasswordHashingBusy`` after ``wait_s``."""
    slots = _slots
    if not slots.acquire(timeout=_wait_s):
        raise PasswordHashingBusy(_wait_s)
    try:
        yield
    finally:
        slots.release()


def _dummy() -> str:
    global _dummy_hash
    if _dummy_hash is None:
        _dummy_hash = _hasher.hash(secrets.token_urlsafe(GENERATED_PASSWORD_BYTES))
    return _dummy_hash


def hash_password(password: str) -> str:
    """The argon2id hash of ``password`` (in a hashing slot; may raise PasswordHashingBusy)."""
    with hashing_slot():
        return _hasher.hash(password.encode("utf-8", "surrogatepass"))


def verify_password(password_hash: str | None, password: str) -> bool:
    """True if ``password`` matches; ``None`` (no such user) still costs one verification.
    Runs in a hashing slot (may raise ``PasswordHashingBusy``)."""
    with hashing_slot():
        try:
            ok = _hasher.verify(
                password_hash or _dummy(), password.encode("utf-8", "surrogatepass")
            )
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
