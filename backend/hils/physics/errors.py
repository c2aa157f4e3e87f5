"""Errors raised while loading model files (machines, cycles)."""

from __future__ import annotations

from pathlib import Path


class ModelFileError(ValueError):
    """A model file is invalid.

    The message always names the file, the key (dotted TOML path or CSV column) and the reason,
    e.g. ``machine.toml: cylinders.boom.bore_m: must be > 0 (got -0.12)``.
    """

    def __init__(self, file: str | Path, key: str, reason: str) -> None:
        self.file = str(file)
        self.key = key
        self.reason = reason
        super().__init__(f"{self.file}: {key}: {reason}")
