"""Names of the shipped machines and cycles: the valid choices an unknown name's error lists.

``list_machines(models_dir)``: the folders of ``<models_dir>/machines`` that hold a
machine.toml; ``list_cycles(models_dir)``: the CSV files of ``<models_dir>/cycles`` (from
``hils.physics.model.cycle``). ``models_dir`` None: the shipped models. Used by the CLI
(``hils simulate``, ``hils study``, ``hils run``), the campaign check and the REST catalog, so
every place names the same choices. (Kept outside ``hils.physics``: an edit there starts a new
numba cache.)
"""

from __future__ import annotations

from pathlib import Path

from hils.physics.model.cycle import list_cycles
from hils.physics.model.machine import default_models_dir

MACHINE_FILE = "machine.toml"

__all__ = ["MACHINE_FILE", "list_cycles", "list_machines", "unknown_name"]


def list_machines(models_dir: Path | None = None) -> list[str]:
    d = (models_dir or default_models_dir()) / "machines"
    if not d.is_dir():
        return []
    return sorted(p.name for p in d.iterdir() if (p / MACHINE_FILE).is_file())


def unknown_name(what: str, name: str, known: list[str]) -> str:
    """``unknown machine 'x' (known: a, b)``."""
    return f"unknown {what} {name!r} (known: {', '.join(known) or 'none'})"
