"""Login rate limiting: exponential backoff per account and per client address.

Each login attempt is counted against two keys, the account name as typed (existing or not,
so the answer never tells which accounts exist) and the client address. An attempt is counted
when it is let through, *before* the password is verified, so that many attempts sent at
once cannot all slip in before the first failure is recorded. For a key with ``n`` attempts
since its last success, after ``free`` attempts each further one locks the key for::

    delay(n) = min(base_s * 2 ** (n - free), max_s)      for n >= free

(defaults 5 free, then 1, 2, 4, 8, 16, 32, 60, 60 ... s), counted from the moment the failure
is known (``failed``: a slow hash does not eat into the wait; ``begin`` already locks from the
attempt's start, so attempts sent in parallel are held back meanwhile). While either key is
locked, a login
is answered **429** with ``Retry-After`` (whole seconds, rounded up) without touching the
password hash or the database. A successful login clears both keys. A key with no attempt for
``forget_after_s`` (15 min) is forgotten, and at most ``max_entries`` keys are kept (the
least recently used go first), so memory is bounded whatever an attacker sends.

The state lives in this process's memory: ``hils serve`` runs one uvicorn worker, so one
``LoginThrottle`` (``app.state.login_throttle``) sees every login; a restart forgets it.
Behind a reverse proxy every client has the proxy's address unless uvicorn is told to trust
its ``X-Forwarded-For`` (``--forwarded-allow-ips``), so the per-client limit then applies to
all clients together.

``refused`` counts the 429 answers per (account, client) since the last audit row update, so
the aggregated failed-login audit row (``hils.app.core.audit.record_failed_login``) can say how many
attempts were turned away without being written to the database one by one.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

DEFAULT_FREE_ATTEMPTS = 5
DEFAULT_BASE_DELAY_S = 1.0
DEFAULT_MAX_DELAY_S = 60.0
DEFAULT_FORGET_AFTER_S = 15 * 60.0
DEFAULT_MAX_ENTRIES = 10_000


@dataclass
class _Entry:
    attempts: int = 0
    locked_until: float = 0.0
    last_s: float = 0.0


def backoff_delay_s(attempts: int, free: int, base_s: float, max_s: float) -> float:
    """Lock after the ``attempts``-th attempt without success (0 while within ``free``)."""
    if attempts < free:
        return 0.0
    return min(base_s * 2.0 ** min(attempts - free, 60), max_s)


class LoginThrottle:
    """Counts login attempts per key (``("user", name)``, ``("client", address)``)."""

    def __init__(
        self,
        free_attempts: int = DEFAULT_FREE_ATTEMPTS,
        base_delay_s: float = DEFAULT_BASE_DELAY_S,
        max_delay_s: float = DEFAULT_MAX_DELAY_S,
        forget_after_s: float = DEFAULT_FORGET_AFTER_S,
        max_entries: int = DEFAULT_MAX_ENTRIES,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if free_attempts < 1 or base_delay_s <= 0 or max_delay_s < base_delay_s:
            raise ValueError("need free_attempts >= 1 and 0 < base_delay_s <= max_delay_s")
        self.free = free_attempts
        self.base_s = base_delay_s
        self.max_s = max_delay_s
        self.forget_after_s = forget_after_s
        self.max_entries = max_entries
        self.clock = clock
        self._entries: OrderedDict[tuple[str, str], _Entry] = OrderedDict()
        self._refused: OrderedDict[tuple[str, str], int] = OrderedDict()
        self._lock = threading.Lock()

    @staticmethod
    def keys(username: str, client: str) -> tuple[tuple[str, str], tuple[str, str]]:
        return ("user", username), ("client", client)

    def _entry(self, key: tuple[str, str], now: float) -> _Entry:
        e = self._entries.get(key)
        if e is not None and now - e.last_s > self.forget_after_s and now >= e.locked_until:
            e = None
        if e is None:
            e = _Entry(last_s=now)
            self._entries[key] = e
        self._entries.move_to_end(key)
        while len(self._entries) > self.max_entries:
            self._entries.popitem(last=False)
        return e

    def begin(self, username: str, client: str) -> float:
        """0.0 and the attempt counted if it may go on; else the seconds to wait (nothing
        counted but the refusal)."""
        with self._lock:
            now = self.clock()
            entries = [self._entry(k, now) for k in self.keys(username, client)]
            wait = max(e.locked_until - now for e in entries)
            if wait > 0:
                pair = (username, client)
                self._refused[pair] = self._refused.get(pair, 0) + 1
                self._refused.move_to_end(pair)
                while len(self._refused) > self.max_entries:
                    self._refused.popitem(last=False)
                return wait
            for e in entries:
                e.attempts += 1
                e.last_s = now
                delay = backoff_delay_s(e.attempts, self.free, self.base_s, self.max_s)
                e.locked_until = now + delay if delay > 0 else 0.0
            return 0.0

    def failed(self, username: str, client: str) -> None:
        """The attempt's password was wrong: its lock runs from now."""
        with self._lock:
            now = self.clock()
            for k in self.keys(username, client):
                e = self._entries.get(k)
                if e is not None:
                    delay = backoff_delay_s(e.attempts, self.free, self.base_s, self.max_s)
                    if delay > 0:
                        e.locked_until = max(e.locked_until, now + delay)

    def cancel(self, username: str, client: str) -> None:
        """Undo ``begin`` for an attempt that was never verified (no hashing slot)."""
        with self._lock:
            for k in self.keys(username, client):
                e = self._entries.get(k)
                if e is not None and e.attempts > 0:
                    e.attempts -= 1
                    delay = backoff_delay_s(e.attempts, self.free, self.base_s, self.max_s)
                    e.locked_until = e.last_s + delay if delay > 0 else 0.0

    def succeeded(self, username: str, client: str) -> None:
        """A correct password: both keys start again from zero."""
        with self._lock:
            for k in self.keys(username, client):
                self._entries.pop(k, None)

    def take_refused(self, username: str, client: str) -> int:
        """The 429s for (account, client) since the last call, and reset that count."""
        with self._lock:
            return self._refused.pop((username, client), 0)

    def attempts(self, username: str, client: str) -> tuple[int, int]:
        """(account attempts, client attempts) since their last success (for tests, metrics)."""
        with self._lock:
            got = [self._entries.get(k) for k in self.keys(username, client)]
            return tuple(e.attempts if e else 0 for e in got)  # type: ignore[return-value]


def retry_after_header(wait_s: float) -> str:
    """``Retry-After`` in whole seconds, rounded up (at least 1)."""
    return str(max(1, math.ceil(wait_s)))
