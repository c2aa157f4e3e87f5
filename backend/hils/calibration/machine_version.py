"""A new machine version with the fitted numbers: the machine's directory copied to
``<models_dir>/machines/<machine>-fit-<YYYYMMDD-HHMMSS>/`` (UTC), its ``machine.toml`` edited
with ``tomlkit`` so that every comment and the layout of the rest survive (inline tables such
as ``line = { length_m = 5.0, ..., loss_coefficient = 3.0 }`` too). Each fitted number is
written exactly (``repr`` of the float: the new machine reproduces the fitted simulation bit
for bit) and its line's comment says where it came from::

    coulomb_friction_N = 3412.5 # fitted to log.mf4 (cycle log-1), 2026-12-18, 95 % CI [3301, 3524]

(the comment column kept where it was when the number's length allows). ``[meta] name``
becomes the new directory's name. The new machine is loaded once (``load_machine``) before the
function returns; a copy that does not load is removed and the error raised.
"""

from __future__ import annotations

import datetime as dt
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class FittedValue:
    """A number to write: dotted key, value [unit], its 95 % interval (None: unknown)."""

    key: str
    value: float
    ci_low: float | None
    ci_high: float | None


def fit_comment(log_name: str, cycle: str, when: dt.datetime, v: FittedValue) -> str:
    ci = (
        f"[{v.ci_low:.6g}, {v.ci_high:.6g}]"
        if v.ci_low is not None and v.ci_high is not None
        else "not identifiable"
    )
    return f"fitted to {log_name} (cycle {cycle}), {when:%Y-%m-%d}, 95 % CI {ci}"


def new_machine_name(machine: str, machines_dir: Path, when: dt.datetime) -> str:
    base = f"{machine}-fit-{when:%Y%m%d-%H%M%S}"
    name, i = base, 2
    while (machines_dir / name).exists():
        name, i = f"{base}-{i}", i + 1
    return name


def edited_machine_text(
    text: str, values: Sequence[FittedValue], comments: Mapping[str, str], new_name: str
) -> str:
    """``text`` (a machine.toml) with ``values`` replaced, each line's comment from
    ``comments`` (by key; several keys on one line are joined with "; "), and the new name."""
    import tomlkit
    from tomlkit.items import InlineTable

    doc = tomlkit.parse(text)
    on_line: dict[int, list[str]] = {}
    for v in values:
        parts = v.key.split(".")
        node: Any = doc
        owner: tuple[Any, str] | None = None
        for part in parts[:-1]:
            child = node[part]
            if owner is None and isinstance(child, InlineTable):
                owner = (node, part)
            node = child
        holder, name = owner or (node, parts[-1])
        before = holder[name]
        ws, width = before.trivia.comment_ws, len(before.as_string())
        node[parts[-1]] = float(v.value)
        after = holder[name]
        texts = on_line.setdefault(id(holder) ^ hash(name), [])
        texts.append(comments[v.key])
        after.comment("; ".join(texts))
        after.trivia.comment_ws = " " * max(1, len(ws) - (len(after.as_string()) - width))
    meta = doc.get("meta")
    if meta is not None and "name" in meta:
        meta["name"] = new_name
    return tomlkit.dumps(doc)


def write_machine_version(
    machine: str,
    models_dir: Path | None,
    values: Sequence[FittedValue],
    log_name: str,
    cycle: str,
    when: dt.datetime | None = None,
) -> Path:
    """Copy the machine's directory with the fitted values; returns the new directory."""
    from hils.physics.model.machine import load_machine, resolve_machine

    when = when or dt.datetime.now(dt.UTC)
    source = resolve_machine(machine, models_dir)
    machines_dir = source.parent.parent
    name = new_machine_name(machine, machines_dir, when)
    target = machines_dir / name
    tmp = machines_dir / f".{name}.tmp"
    shutil.copytree(source.parent, tmp)
    try:
        comments = {v.key: fit_comment(log_name, cycle, when, v) for v in values}
        text = edited_machine_text(source.read_text(), values, comments, name)
        (tmp / source.name).write_text(text)
        load_machine(tmp / source.name, mode="simulation")  # it must load
        tmp.rename(target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return target
