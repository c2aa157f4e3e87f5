"""The bench controller's session rule: which run's commands the bench acts on.

Every bench frame carries a ``Session`` value (``protocol.py``; 0 = none). The rule, as the DBC
comment states it for a real bench controller and as the virtual bench implements it:

* **pinned**: the console pins the run's session on the bench before the run
  (``SessionGate.pin``; the virtual bench's control channel). Only frames of that session act;
  every other frame is rejected and counted as ``bad_session``.
* **latched**, with none pinned: the first valid ``HilsHeartbeat`` with a non-zero session that
  arrives while both drives are disabled latches its session. While a session is latched,
  frames of any other session are rejected and counted (``bad_session``) until the latched
  session has sent no valid frame for ``command_timeout_s`` (the bench file); then the latch
  is released and the counter sync forgotten, so the next run can latch.
* with no session pinned or latched, no command acts (each is counted as ``bad_session``): a
  tool that sends commands without a session, or before its first heartbeat, drives nothing.

Silence is judged where the bench's command watchdog judges it, after the frames waiting in
its receive buffer have been handled: a stall of the bench itself (frames of the session
queued meanwhile) is not silence of the session. Feedback frames carry the session accepted
(0 while none). The rejection happens in
``protocol.Receiver`` (after the CRC, before the counter rule) whenever a session is accepted;
while none is, the Receiver passes every session and ``admit`` refuses the commands itself.
"""

from __future__ import annotations

from collections.abc import Iterable

from .codec import RecordBase
from .protocol import BAD_SESSION, NO_SESSION, Receiver, Transmitter, check_session


class SessionGate:
    """Session state of one bench: ``session`` accepted now (0 = none), ``pinned`` (0 = none).

    ``rx`` is the bench's receiver of the HILS commands, ``transmitters`` its feedback
    transmitters (they carry ``session``), ``heartbeat`` the Receiver's ``HilsHeartbeat``
    record, ``silence_ns`` how long a latched session may send nothing valid.
    """

    def __init__(
        self,
        rx: Receiver,
        transmitters: Iterable[Transmitter],
        heartbeat: RecordBase,
        silence_ns: int,
    ) -> None:
        self.rx = rx
        self.transmitters = tuple(transmitters)
        self.heartbeat = heartbeat
        self.silence_ns = silence_ns
        self.session = NO_SESSION
        self.pinned = NO_SESSION
        self.last_valid_ns = 0  # last frame of the accepted session
        self.releases = 0  # latches released after silence
        self._set(NO_SESSION)

    def _set(self, session: int) -> None:
        self.session = session
        self.rx.session = session if session else None
        for tx in self.transmitters:
            tx.session = session
        self.rx.reset()  # the next frame of each message syncs its counter

    def pin(self, session: int, now_ns: int) -> None:
        """Accept only ``session`` from now on (0: unpin, back to the latch rule)."""
        self.pinned = check_session(session)
        self._set(self.pinned)
        self.last_valid_ns = now_ns

    def release_if_silent(self, now_ns: int) -> bool:
        """Release a latched (not pinned) session silent for ``silence_ns``; True if released."""
        if self.session and not self.pinned and now_ns - self.last_valid_ns > self.silence_ns:
            self._set(NO_SESSION)
            self.releases += 1
            return True
        return False

    def admit(self, record: RecordBase, now_ns: int, drives_disabled: bool) -> bool:
        """True when a frame the Receiver accepted may act (a command of the session).

        With no session accepted, a heartbeat of a non-zero session while both drives are
        disabled latches it (the heartbeat itself does not act); any other frame is refused
        and counted as ``bad_session``.
        """
        if self.session:
            self.last_valid_ns = now_ns  # the Receiver passed only frames of this session
            return True
        if record is self.heartbeat and record.session and drives_disabled:
            self._set(record.session)
            self.last_valid_ns = now_ns
            return False
        self.rx.refuse(BAD_SESSION)
        return False
