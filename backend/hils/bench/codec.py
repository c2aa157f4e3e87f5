"""Struct codec of the bench messages, generated from the DBC at start-up (cantools parses it).

For every message of the bench DBC this module writes, once, a Python encoder and a decoder
specialised to that message's layout and compiles them (``compile``/``exec`` of source built
from cantools' parsed signals: start bit, length, signedness, scale, offset, range, value
table). Per frame they do integer arithmetic on one 64-bit word and a ``struct.pack_into``
into a preallocated buffer; no dictionary, no cantools call, no ``can.Message``.

Frame layout every bench message shares (checked by ``protocol.load_database``), little endian
(Intel), 8 data bytes, classic CAN or CAN FD::

    bits  0..31  the message's own signals
    bits 32..47  Session      (16 bits, unsigned): the run's session value, 0 = none
    bits 48..51  AliveCounter (4 bits): +1 mod 16 per frame of the message
    bits 52..55  the message's own signals (CommandEcho in the feedbacks)
    bits 56..63  CRC8 = CRC-8 SAE J1850 over bytes 0..6 (``crc.py``)

Encoding, per signal, exactly as cantools 45 ``Message.encode(strict=True)`` does it: the range
check compares the physical value ``v`` with ``[minimum - |scale| 1e-6, maximum + |scale| 1e-6]``
(skipped when the raw value is an entry of the signal's value table); then the raw value is
``round(v)`` (scale 1, offset 0), ``round(divmod...)`` for integer scale/offset (cantools'
``LinearIntegerConversion``) or ``round((v - offset) / scale)``; a raw value that does not fit
the signal's bits raises, as cantools' bit packer does. The word is
``OR_i (raw_i mod 2^len_i) << start_i``. A non-finite value raises a ``ValueError`` that says
so; every error names ``Message.Signal``.

Decoding is the inverse: ``raw = (word >> start) & (2^len - 1)``, two's complement for signed
signals, value ``raw * scale + offset`` (``raw`` itself for scale 1, offset 0: an ``int``, as
cantools returns it), and a range check with the same tolerance (emitted only for signals
whose raw range reaches outside their DBC range, e.g. a 2-bit ``Mode`` with values 0..1).
``tests/unit/test_bench_codec.py`` checks both directions against cantools bit for bit.

Only little-endian integer signals of non-multiplexed messages are supported (the bench DBC has
no other kind); anything else raises ``ModelFileError`` naming ``SG_ Message.Signal``.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..physics.errors import ModelFileError
from .crc import FINAL_XOR, INITIAL_VALUE, PAIR_TABLE, TABLE

ALIVE_COUNTER = "AliveCounter"
SESSION = "Session"
CRC_SIGNAL = "CRC8"
PROTOCOL_SIGNALS = (SESSION, ALIVE_COUNTER, CRC_SIGNAL)  # set by the protocol, not the caller
FRAME_LENGTH_BYTES = 8
CRC_BYTE_INDEX = 7  # CRC8 covers bytes 0..6
SESSION_START_BIT = 32
SESSION_BITS = 16
ALIVE_COUNTER_START_BIT = 48
ALIVE_COUNTER_BITS = 4
RANGE_TOLERANCE_SCALES = 1e-6  # cantools' strict range slack, in units of the signal's scale

_WORD = struct.Struct("<Q")  # the 8 data bytes as one little-endian 64-bit word


class SignalLayout:
    """One user signal of a message, as the generated code uses it."""

    __slots__ = (
        "choices",
        "conversion",
        "index",
        "length",
        "lower",
        "maximum",
        "minimum",
        "name",
        "offset",
        "raw_max",
        "raw_min",
        "scale",
        "signed",
        "start",
        "upper",
    )

    def __init__(self, index: int, signal: Any, path: str, message_name: str) -> None:
        key = f"SG_ {message_name}.{signal.name}"
        if signal.byte_order != "little_endian":
            raise ModelFileError(path, key, "the struct codec supports little-endian signals only")
        if signal.is_float:
            raise ModelFileError(path, key, "the struct codec supports integer signals only")
        if signal.multiplexer_ids or signal.is_multiplexer:
            raise ModelFileError(path, key, "the struct codec supports no multiplexing")
        self.index = index
        self.name: str = signal.name
        self.start: int = signal.start
        self.length: int = signal.length
        self.signed: bool = signal.is_signed
        conv = signal.conversion
        inner = getattr(conv, "_conversion", conv)  # NamedSignalConversion wraps the numeric one
        self.conversion: str = type(inner).__name__
        if self.conversion not in (
            "IdentityConversion",
            "LinearIntegerConversion",
            "LinearConversion",
        ):
            raise ModelFileError(path, key, f"unsupported conversion {self.conversion}")
        self.scale = conv.scale
        self.offset = conv.offset
        self.choices = frozenset(conv.choices) if conv.choices else frozenset()
        self.minimum = signal.minimum
        self.maximum = signal.maximum
        slack = abs(self.scale) * RANGE_TOLERANCE_SCALES
        self.lower = -math.inf if self.minimum is None else self.minimum - slack
        self.upper = math.inf if self.maximum is None else self.maximum + slack
        if self.signed:
            self.raw_min, self.raw_max = -(1 << (self.length - 1)), (1 << (self.length - 1)) - 1
        else:
            self.raw_min, self.raw_max = 0, (1 << self.length) - 1

    def physical(self, raw: int) -> float:
        """Decoded value of ``raw`` (what the generated decoder computes)."""
        if self.conversion == "IdentityConversion":
            return raw
        return raw * self.scale + self.offset

    @property
    def encode_may_overflow(self) -> bool:
        """True unless every value passing the range check has a raw value that fits the bits
        (then the encoder skips the raw check; the raw value is monotonic in the value)."""
        if not (math.isfinite(self.lower) and math.isfinite(self.upper)):
            return True
        a, b = _raw_value(self, self.lower), _raw_value(self, self.upper)
        inside = self.raw_min <= min(a, b) and max(a, b) <= self.raw_max
        return not inside or any(not self.raw_min <= c <= self.raw_max for c in self.choices)

    @property
    def decode_needs_range_check(self) -> bool:
        """True when some raw value decodes outside [lower, upper] (else the check is skipped)."""
        a, b = self.physical(self.raw_min), self.physical(self.raw_max)
        return not (self.lower <= min(a, b) and max(a, b) <= self.upper)


class RecordBase:
    """Decoded frame of one message: one attribute per user signal (generated subclass), plus
    ``session``, ``counter`` and ``rx_ns`` (monotonic arrival time, 0 = never)."""

    __slots__ = ("counter", "rx_ns", "session")
    signal_names: tuple[str, ...] = ()
    message_name = ""

    def __init__(self) -> None:
        for name in self.signal_names:
            setattr(self, name, 0)
        self.counter = 0
        self.session = 0
        self.rx_ns = 0

    def as_dict(self) -> dict[str, Any]:
        """The user signals as ``{name: value}`` (a new dict: for tests and tools, not the loop)."""
        return {name: getattr(self, name) for name in self.signal_names}


class MessageCodec:
    """Generated encoder/decoder of one message.

    ``encode(buf, offset, counter, session, *values)`` writes the 8 data bytes (CRC included)
    into ``buf[offset:offset + 8]``; ``values`` are the user signals in DBC order
    (``signal_names``), physical units. ``decode(data, record)`` fills ``record`` (an instance
    of ``record_type``) from 8 bytes and returns True, or returns False and leaves ``record``
    untouched when a value lies outside its DBC range. Neither checks CRC, counter or session:
    ``protocol.Receiver`` does, in that order, before decoding.
    """

    def __init__(self, message: Any, path: str = "") -> None:
        self.name: str = message.name
        self.frame_id: int = message.frame_id
        self.length: int = message.length
        self.is_fd: bool = bool(message.is_fd)
        if message.is_multiplexed():
            raise ModelFileError(path, f"BO_ {self.name}", "the struct codec has no multiplexing")
        user = [s for s in message.signals if s.name not in PROTOCOL_SIGNALS]
        self.signals = tuple(SignalLayout(i, s, path, self.name) for i, s in enumerate(user))
        self.signal_names = tuple(s.name for s in self.signals)
        self.record_type: type[RecordBase] = type(
            f"{self.name}Record",
            (RecordBase,),
            {
                "__slots__": self.signal_names,
                "signal_names": self.signal_names,
                "message_name": self.name,
            },
        )
        self.encode: Callable[..., None] = self._compile_encoder()
        self.decode: Callable[[Any, RecordBase], bool] = self._compile_decoder()

    # ------------------------------------------------------------------ error paths (slow)
    def _refuse(self, index: int, value: Any) -> int:
        """Called by the encoder when ``value`` is outside the range: raise, or return the raw
        value when it is an entry of the signal's value table (cantools accepts those)."""
        s = self.signals[index]
        where = f"{self.name}.{s.name}"
        if not isinstance(value, int | float) and not hasattr(value, "__float__"):
            raise ValueError(f"{where}: value must be a number (got {value!r})")
        if not math.isfinite(value):
            raise ValueError(f"{where}: value must be finite (got {value})")
        raw = _raw_value(s, value)
        if raw in s.choices:
            return raw
        raise ValueError(f"{where}: value {value} outside the DBC range [{s.minimum}, {s.maximum}]")

    def _raw_overflow(self, index: int, value: Any, raw: int) -> None:
        s = self.signals[index]
        raise ValueError(
            f"{self.name}.{s.name}: value {value} (raw {raw}) does not fit in {s.length} bits"
        )

    # ------------------------------------------------------------------ generated code
    def _namespace(self) -> dict[str, Any]:
        ns: dict[str, Any] = {
            "pack_into": _WORD.pack_into,
            "from_bytes": int.from_bytes,
            "T": TABLE,
            "T2": PAIR_TABLE,
            "refuse": self._refuse,
            "overflow": self._raw_overflow,
        }
        for s in self.signals:
            i = s.index
            ns[f"LO{i}"], ns[f"HI{i}"] = s.lower, s.upper
            ns[f"SC{i}"], ns[f"OF{i}"] = s.scale, s.offset
            ns[f"RMIN{i}"], ns[f"RMAX{i}"] = s.raw_min, s.raw_max
        return ns

    def _compile_encoder(self) -> Callable[..., None]:
        args = ", ".join(f"v{s.index}" for s in self.signals)
        lines = [f"def encode(buf, off, counter, session{', ' if args else ''}{args}):"]
        terms = [f"(session << {SESSION_START_BIT})", f"(counter << {ALIVE_COUNTER_START_BIT})"]
        for s in self.signals:
            i = s.index
            lines.append(f"    if not (LO{i} <= v{i} <= HI{i}):")
            lines.append(f"        r{i} = refuse({i}, v{i})")
            lines.append("    else:")
            lines += ["        " + line for line in _raw_expression(s)]
            if s.encode_may_overflow:
                lines.append(f"    if not (RMIN{i} <= r{i} <= RMAX{i}):")
                lines.append(f"        overflow({i}, v{i}, r{i})")
            mask = (1 << s.length) - 1
            terms.append(f"((r{i} & {mask:#x}) << {s.start})")
        lines.append("    w = " + " | ".join(terms))
        # CRC over bytes 0..6 of the word, two bytes per lookup (crc.PAIR_TABLE), then byte 6
        lines.append(f"    c = T2[(({INITIAL_VALUE:#x} ^ (w & 0xFF)) << 8) | ((w >> 8) & 0xFF)]")
        lines.append("    c = T2[((c ^ ((w >> 16) & 0xFF)) << 8) | ((w >> 24) & 0xFF)]")
        lines.append("    c = T2[((c ^ ((w >> 32) & 0xFF)) << 8) | ((w >> 40) & 0xFF)]")
        lines.append("    c = T[c ^ ((w >> 48) & 0xFF)]")
        lines.append(f"    pack_into(buf, off, w | ((c ^ {FINAL_XOR:#x}) << {8 * CRC_BYTE_INDEX}))")
        return self._exec("\n".join(lines), "encode")

    def _compile_decoder(self) -> Callable[[Any, RecordBase], bool]:
        lines = ["def decode(data, rec):", "    w = from_bytes(data, 'little')"]
        for s in self.signals:
            i = s.index
            mask = (1 << s.length) - 1
            lines.append(f"    r{i} = (w >> {s.start}) & {mask:#x}")
            if s.signed:
                sign = 1 << (s.length - 1)
                lines.append(f"    if r{i} & {sign:#x}:")
                lines.append(f"        r{i} -= {1 << s.length:#x}")
            if s.conversion == "IdentityConversion":
                lines.append(f"    v{i} = r{i}")
            else:
                lines.append(f"    v{i} = r{i} * SC{i} + OF{i}")
            if s.decode_needs_range_check:
                lines.append(f"    if not (LO{i} <= v{i} <= HI{i}):")
                lines.append("        return False")
        for s in self.signals:
            lines.append(f"    rec.{s.name} = v{s.index}")
        lines.append(f"    rec.session = (w >> {SESSION_START_BIT}) & {(1 << SESSION_BITS) - 1:#x}")
        lines.append(
            f"    rec.counter = (w >> {ALIVE_COUNTER_START_BIT}) & {(1 << ALIVE_COUNTER_BITS) - 1}"
        )
        lines.append("    return True")
        return self._exec("\n".join(lines), "decode")

    def _exec(self, source: str, name: str) -> Callable[..., Any]:
        ns = self._namespace()
        code = compile(source, f"<bench codec {self.name}.{name}>", "exec")
        exec(code, ns)  # source built above from the parsed DBC only
        fn = ns[name]
        fn.__doc__ = f"Generated {name} of {self.name}:\n\n{source}"
        return fn

    # ------------------------------------------------------------------ conveniences
    def encode_values(self, counter: int, session: int, values: Sequence[Any]) -> bytearray:
        """8 new bytes of a frame (for tests and tools; the loop encodes into its own buffer)."""
        buf = bytearray(self.length)
        self.encode(buf, 0, counter, session, *values)
        return buf


def _raw_value(s: SignalLayout, value: float) -> int:
    """Raw value as cantools' ``numeric_scaled_to_raw`` computes it (slow path)."""
    if s.conversion == "IdentityConversion":
        return round(value)
    if s.conversion == "LinearIntegerConversion":
        raw = value - s.offset
        quotient, remainder = divmod(raw, s.scale)
        return round(quotient if remainder == 0 else raw / s.scale)
    return round((value - s.offset) / s.scale)


def _raw_expression(s: SignalLayout) -> list[str]:
    """Source lines computing ``r<i>`` from ``v<i>`` (the fast path of ``_raw_value``)."""
    i = s.index
    if s.conversion == "IdentityConversion":
        return [f"r{i} = round(v{i})"]
    if s.conversion == "LinearIntegerConversion":
        return [
            f"t{i} = v{i} - OF{i}",
            f"q{i}, m{i} = divmod(t{i}, SC{i})",
            f"r{i} = round(q{i} if m{i} == 0 else t{i} / SC{i})",
        ]
    return [f"r{i} = round((v{i} - OF{i}) / SC{i})"]


def crc_ok(data: Any) -> bool:
    """True when byte 7 is the CRC-8 SAE J1850 of bytes 0..6 (unrolled, two bytes a lookup)."""
    t2 = PAIR_TABLE
    c = t2[((INITIAL_VALUE ^ data[0]) << 8) | data[1]]
    c = t2[((c ^ data[2]) << 8) | data[3]]
    c = t2[((c ^ data[4]) << 8) | data[5]]
    return (TABLE[c ^ data[6]] ^ FINAL_XOR) == data[CRC_BYTE_INDEX]


def build_codecs(db: Any, path: str | Path = "") -> dict[str, MessageCodec]:
    """One ``MessageCodec`` per message of a parsed cantools database, by message name."""
    return {m.name: MessageCodec(m, str(path)) for m in db.messages}
