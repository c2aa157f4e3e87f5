"""Bench CAN protocol built from the DBC (cantools): framing, alive counter, CRC, checks.

Every bench message is a CAN 2.0A data frame of 8 bytes, little endian, with an ``AliveCounter``
(4 bits, +1 mod 16 per frame of that message) and a ``CRC8`` in byte 7: CRC-8 SAE J1850 over
bytes 0..6 (``crc.crc8_sae_j1850``). The DBC carries no CRC semantics; this module adds them.

Sign conventions (the DBC's comments): speed positive = swing motor shaft positive
(counter-clockwise swing seen from above); ``TorqueCmd``/``TorqueMeasured`` = load torque the
dynamometer applies against positive rotation (positive brakes a positively turning motor), the
sign of the plant signal ``shaft_torque_Nm``.

``Transmitter`` encodes with cantools' strict range check; ``Receiver`` validates incoming frames
and counts every rejection by reason (``REJECT_REASONS``).
"""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, cast

import can
import cantools
from cantools.database.can import Database, Message
from cantools.database.errors import EncodeError

from ..physics.errors import ModelFileError
from .crc import crc8_sae_j1850

# Message names (fixed by the interface spec; the DBC must define all of them).
HILS_INVERTER_CMD = "HilsInverterCmd"
HILS_DYNO_CMD = "HilsDynoCmd"
HILS_HEARTBEAT = "HilsHeartbeat"
INVERTER_FEEDBACK = "InverterFeedback"
DYNO_FEEDBACK = "DynoFeedback"
BENCH_HEARTBEAT = "BenchHeartbeat"
COMMAND_MESSAGES = (HILS_INVERTER_CMD, HILS_DYNO_CMD, HILS_HEARTBEAT)  # HILS -> bench
FEEDBACK_MESSAGES = (INVERTER_FEEDBACK, DYNO_FEEDBACK, BENCH_HEARTBEAT)  # bench -> HILS

ALIVE_COUNTER = "AliveCounter"
CRC_SIGNAL = "CRC8"
FRAME_LENGTH_BYTES = 8  # every bench frame is a full classic CAN frame
CRC_BYTE_INDEX = 7  # CRC8 occupies the last byte and covers bytes 0..6
ALIVE_COUNTER_START_BIT = 48  # low nibble of byte 6
ALIVE_COUNTER_BITS = 4
COUNTER_MODULUS = 1 << ALIVE_COUNTER_BITS  # 16
MAX_STANDARD_ID = 0x7FF  # CAN 2.0A 11-bit identifier
RANGE_TOLERANCE_SCALES = 1e-6  # decoded-value range slack, in units of the signal's scale

# Rejection reasons counted by Receiver (plus the non-error "foreign", see Receiver).
UNKNOWN_ID = "unknown_id"
BAD_LENGTH = "bad_length"
BAD_CRC = "bad_crc"
COUNTER_REPEAT = "counter_repeat"
COUNTER_SKIP = "counter_skip"
DECODE_ERROR = "decode_error"
FOREIGN = "foreign"
REJECT_REASONS = (UNKNOWN_ID, BAD_LENGTH, BAD_CRC, COUNTER_REPEAT, COUNTER_SKIP, DECODE_ERROR)


def load_database(dbc_path: str | Path) -> Database:
    """Parse the bench DBC and check the layout this module relies on.

    Raises ModelFileError (file, ``BO_ <message>`` or ``SG_ <message>.<signal>``, reason) when a
    spec message is missing, a frame is not 8 bytes with a standard id, or the alive counter /
    CRC signals are not where ``Transmitter``/``Receiver`` put and read them.
    """
    path = Path(dbc_path)
    try:
        db = cantools.database.load_file(str(path), database_format="dbc", strict=True)
    except FileNotFoundError:
        raise ModelFileError(path, "dbc", "file not found") from None
    except Exception as exc:  # cantools raises assorted parse errors
        raise ModelFileError(path, "dbc", f"cannot parse: {exc}") from exc
    assert isinstance(db, Database)
    names = {m.name for m in db.messages}
    for name in COMMAND_MESSAGES + FEEDBACK_MESSAGES:
        if name not in names:
            raise ModelFileError(path, f"BO_ {name}", "message missing")
    for m in db.messages:
        _check_layout(path, m)
    return db


def _check_layout(path: Path, m: Message) -> None:
    key = f"BO_ {m.name}"
    if m.length != FRAME_LENGTH_BYTES:
        raise ModelFileError(path, key, f"length must be {FRAME_LENGTH_BYTES} (got {m.length})")
    if m.is_extended_frame or m.frame_id > MAX_STANDARD_ID:
        raise ModelFileError(path, key, "must use an 11-bit standard id")
    sig = {s.name: s for s in m.signals}
    counter = sig.get(ALIVE_COUNTER)
    if counter is None or (counter.start, counter.length) != (
        ALIVE_COUNTER_START_BIT,
        ALIVE_COUNTER_BITS,
    ):
        raise ModelFileError(
            path,
            f"SG_ {m.name}.{ALIVE_COUNTER}",
            f"must be {ALIVE_COUNTER_BITS} bits at bit {ALIVE_COUNTER_START_BIT}",
        )
    crc = sig.get(CRC_SIGNAL)
    if crc is None or (crc.start, crc.length, crc.byte_order) != (
        8 * CRC_BYTE_INDEX,
        8,
        "little_endian",
    ):
        raise ModelFileError(path, f"SG_ {m.name}.{CRC_SIGNAL}", "must be byte 7 (bits 56..63)")


class Transmitter:
    """Encoder of one message: own alive counter, CRC, strict range check.

    ``frame(values)`` takes every signal of the message except ``AliveCounter`` and ``CRC8``
    (physical units, the DBC's scaling). A value outside the DBC range, a missing or unknown
    signal, or a NaN/Inf raises ``ValueError`` naming the message and signal: callers clamp
    first. The counter starts at 0 and advances by 1 mod 16 per *successful* call, so a refused
    frame leaves no gap in the sequence.
    """

    def __init__(self, db: Database, message_name: str) -> None:
        self.message: Message = db.get_message_by_name(message_name)
        self.name = message_name
        self.frame_id: int = self.message.frame_id
        self.counter = 0  # value the next frame carries

    def frame(self, values: Mapping[str, Any]) -> can.Message:
        """Encoded ``can.Message`` (8 bytes, standard id) carrying ``values``."""
        for key, value in values.items():
            if key in (ALIVE_COUNTER, CRC_SIGNAL):
                raise ValueError(f"{self.name}.{key} is set by the Transmitter, not the caller")
            if isinstance(value, numbers.Real) and not math.isfinite(value):
                raise ValueError(f"{self.name}.{key}: value must be finite (got {value})")
        data = dict(values)
        data[ALIVE_COUNTER] = self.counter
        data[CRC_SIGNAL] = 0
        try:
            payload = bytearray(self.message.encode(data, strict=True))
        except (EncodeError, KeyError, TypeError, ValueError, OverflowError) as exc:
            raise ValueError(f"{self.name}: {exc}") from exc
        payload[CRC_BYTE_INDEX] = crc8_sae_j1850(payload[:CRC_BYTE_INDEX])
        self.counter = (self.counter + 1) % COUNTER_MODULUS
        return can.Message(
            arbitration_id=self.frame_id,
            is_extended_id=False,
            dlc=FRAME_LENGTH_BYTES,
            data=payload,
        )


class _Accepted:
    """Per-message decode data of a Receiver (precomputed once)."""

    __slots__ = ("limits", "message", "name")

    def __init__(self, message: Message) -> None:
        self.message = message
        self.name: str = message.name
        # (signal, lower, upper) with a slack of a millionth of the scale for float rounding
        self.limits = [
            (s.name, *_physical_range(s))
            for s in message.signals
            if s.name not in (ALIVE_COUNTER, CRC_SIGNAL)
        ]


def _physical_range(signal: Any) -> tuple[float, float]:
    """DBC [min|max] of a signal widened by RANGE_TOLERANCE_SCALES of its scale (None: inf)."""
    slack = abs(signal.scale) * RANGE_TOLERANCE_SCALES
    lower = -math.inf if signal.minimum is None else signal.minimum - slack
    upper = math.inf if signal.maximum is None else signal.maximum + slack
    return lower, upper


class Receiver:
    """Validator/decoder of the messages named in ``accept``.

    ``accept(msg)`` returns ``(message name, values)`` for a good frame (values in physical
    units, without ``AliveCounter`` and ``CRC8``) and None otherwise. Checks, in order:

    * ``unknown_id``: id not in the DBC, an extended id, or an error frame;
      an id in the DBC but not in ``accept`` (e.g. our own commands seen on the bus) is
      ignored and counted as ``foreign``, which is not an error;
    * ``bad_length``: not exactly 8 data bytes (remote frames included);
    * ``bad_crc``: byte 7 differs from CRC-8 SAE J1850 of bytes 0..6;
    * counter rule, per message: the first CRC-valid frame after construction or ``reset()``
      is accepted and syncs; afterwards the counter must be previous + 1 mod 16. A repeat
      (``counter_repeat``) or any other value (``counter_skip``) is rejected *and resyncs* to
      the received counter, so one lost frame costs exactly one more rejection (the frame after
      the gap) and the next in-sequence frame is accepted again;
    * ``decode_error``: cantools cannot decode, or a value lies outside the DBC range (e.g. a
      reserved ``Mode`` or ``State`` code). Such a frame has already advanced the counter.

    ``counts`` holds every reason (0 until it occurs) and ``foreign``; ``accepted`` the number
    of returned frames; ``last_rx_ns[name]`` the ``time.monotonic_ns()`` of the last accepted
    frame of each accepted message (0 = none yet).
    """

    def __init__(self, db: Database, accept: Iterable[str]) -> None:
        self._known_ids = {m.frame_id for m in db.messages}
        self._accept: dict[int, _Accepted] = {}
        for name in accept:
            m = db.get_message_by_name(name)
            self._accept[m.frame_id] = _Accepted(m)
        self.counts: dict[str, int] = dict.fromkeys((*REJECT_REASONS, FOREIGN), 0)
        self.accepted = 0
        self.last_rx_ns: dict[str, int] = {a.name: 0 for a in self._accept.values()}
        self._last_counter: dict[int, int | None] = dict.fromkeys(self._accept)

    def reset(self) -> None:
        """Forget the counter sync (the next frame of each message is accepted and syncs)."""
        for frame_id in self._last_counter:
            self._last_counter[frame_id] = None

    def _reject(self, reason: str) -> None:
        self.counts[reason] += 1

    def accept(self, msg: can.Message) -> tuple[str, dict[str, Any]] | None:
        """Check and decode one received frame; None when rejected or foreign (counted)."""
        plain = not (msg.is_extended_id or msg.is_error_frame)
        entry = self._accept.get(msg.arbitration_id) if plain else None
        if entry is None:
            known = plain and msg.arbitration_id in self._known_ids
            self._reject(FOREIGN if known else UNKNOWN_ID)
            return None
        data = msg.data
        if msg.is_remote_frame or data is None or len(data) != FRAME_LENGTH_BYTES:
            self._reject(BAD_LENGTH)
            return None
        if crc8_sae_j1850(data[:CRC_BYTE_INDEX]) != data[CRC_BYTE_INDEX]:
            self._reject(BAD_CRC)
            return None
        counter = data[ALIVE_COUNTER_START_BIT // 8] & (COUNTER_MODULUS - 1)
        previous = self._last_counter[msg.arbitration_id]
        self._last_counter[msg.arbitration_id] = counter
        if previous is not None and counter != (previous + 1) % COUNTER_MODULUS:
            self._reject(COUNTER_REPEAT if counter == previous else COUNTER_SKIP)
            return None
        try:
            values = entry.message.decode(bytes(data), decode_choices=False, scaling=True)
        except Exception:  # cantools raises assorted decode errors
            self._reject(DECODE_ERROR)
            return None
        assert isinstance(values, dict)
        for signal, lower, upper in entry.limits:
            v = cast(float, values[signal])  # numeric: decode_choices=False
            if not lower <= v <= upper:
                self._reject(DECODE_ERROR)
                return None
        del values[ALIVE_COUNTER], values[CRC_SIGNAL]
        self.accepted += 1
        self.last_rx_ns[entry.name] = time.monotonic_ns()
        return entry.name, values
