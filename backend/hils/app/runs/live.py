"""The live stream moved to ``hils.app.live`` (frames, tick, hub, publisher, feeds, console,
gateway); this module keeps the old names for their importers: ``LiveHub`` was the console's
producer-and-viewer object, now ``hils.app.live.console.ConsoleLive``."""

from __future__ import annotations

from hils.app.live.console import ConsoleLive as LiveHub
from hils.app.live.hub import LiveClient
from hils.app.live.publisher import BATCH_HZ_RANGE, DEFAULT_BATCH_HZ, HEARTBEAT_S
from hils.app.live.signals import ALL, DEFAULT_SAMPLES_PER_S, DEFAULT_SIGNALS

__all__ = [
    "ALL",
    "BATCH_HZ_RANGE",
    "DEFAULT_BATCH_HZ",
    "DEFAULT_SAMPLES_PER_S",
    "DEFAULT_SIGNALS",
    "HEARTBEAT_S",
    "LiveClient",
    "LiveHub",
]
