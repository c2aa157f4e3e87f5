"""Opening the bench bus (the only ``can.Bus(...)`` call of the project) and draining it.

``open_bus(settings.bus)`` works for every python-can interface; for ``socketcand`` it passes
host and port and ``tcp_tune=True`` (TCP_NODELAY, and TCP_QUICKACK after each read/write).

python-can 4.6.1's socketcand client compares the whole first read after ``< rawmode >`` with
``< ok >``: if a frame from the bus arrives in the same read, the constructor raises
``CanError("Expected '< ok >' got: '< ok >< frame ...'")``. The HILS hub
(``socketcand_server``) avoids this by joining a client to the bus only some time after its
``< ok >``; a third-party socketcand server on a busy bus does not, so ``open_bus`` retries
the connection a few times on that error.
"""

from __future__ import annotations

import logging
from typing import Any

import can

from .settings import SOCKETCAND, BusSettings

log = logging.getLogger(__name__)

SOCKETCAND_OPEN_ATTEMPTS = 3  # handshake retries (see the module docstring)
DRAIN_MAX_FRAMES = 64  # default cap of one drain call: 16 periods of the 4 frames per ms


def bus_kwargs(bus_settings: BusSettings, **overrides: Any) -> dict[str, Any]:
    """Keyword arguments ``open_bus`` passes to ``can.Bus`` (``overrides`` win)."""
    kwargs: dict[str, Any] = {
        "interface": bus_settings.interface,
        "channel": bus_settings.channel,
        "bitrate": bus_settings.bitrate_bit_per_s,
    }
    if bus_settings.interface == SOCKETCAND:
        kwargs.update(host=bus_settings.host, port=bus_settings.port, tcp_tune=True)
    kwargs.update(bus_settings.options)
    kwargs.update(overrides)
    return kwargs


def open_bus(bus_settings: BusSettings, **overrides: Any) -> can.BusABC:
    """Open the bench bus; ``overrides`` replace any keyword (e.g. ``port=hub.port``)."""
    kwargs = bus_kwargs(bus_settings, **overrides)
    attempts = SOCKETCAND_OPEN_ATTEMPTS if kwargs["interface"] == SOCKETCAND else 1
    for attempt in range(1, attempts + 1):
        try:
            return can.Bus(**kwargs)
        except can.CanError as exc:
            if attempt == attempts or "Expected" not in str(exc):
                raise
            log.warning("socketcand handshake failed (%s), retrying", exc)
    raise AssertionError("unreachable")


def drain(bus: can.BusABC, max_frames: int = DRAIN_MAX_FRAMES) -> list[can.Message]:
    """Every frame already received, up to ``max_frames``, without waiting (``recv(timeout=0)``)."""
    frames: list[can.Message] = []
    while len(frames) < max_frames:
        msg = bus.recv(timeout=0)
        if msg is None:
            break
        frames.append(msg)
    return frames
