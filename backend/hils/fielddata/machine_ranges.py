"""The ranges an imported cycle is checked against, from the machine it is for.

* pilot pressure: ``|p| <= cycle.MAX_PILOT_PA`` (5 MPa), the bound ``load_cycle`` enforces;
* motor speed target: ``|w| <= [inverter] speed_limit_rad_per_s`` of the machine file (the
  limit of the inverter's speed reference: 209.44 rad/s, 2,000 rpm, for excavator-20t);
* the reducer ratio (motor / upper structure) that turns an upper-structure speed into the
  motor's: ``[reducer] ratio`` (``Machine.reducer_ratio``);
* the trace signals of a simulation of the machine (``signal_table.build_signal_table`` in
  simulation mode, the superset of the HILS plant's) with the unit token each name carries.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from hils.model_names import list_machines, unknown_name
from hils.physics.model.cycle import MAX_PILOT_PA
from hils.physics.units import token_of_name


@dataclass(frozen=True)
class MachineRanges:
    name: str
    reducer_ratio: float
    max_pilot_Pa: float
    max_motor_speed_rad_per_s: float
    signals: dict[str, str]  # trace signal -> unit token ("" if its name carries none)


class UnknownMachine(LookupError):
    pass


def machine_ranges(name: str, models_dir: Path) -> MachineRanges:
    """The ranges of machine ``name`` in ``models_dir``; ``UnknownMachine`` lists the known."""
    known = list_machines(models_dir)
    if name not in known:
        raise UnknownMachine(unknown_name("machine", name, known))
    file = models_dir / "machines" / name / "machine.toml"
    return _ranges(name, str(models_dir), file.stat().st_mtime_ns)


@lru_cache(maxsize=8)
def _ranges(name: str, models_dir: str, _mtime_ns: int) -> MachineRanges:
    from hils.physics.model.machine import load_machine
    from hils.physics.signal_table import build_signal_table

    m = load_machine(name, Path(models_dir), mode="simulation")
    names = build_signal_table(m).names
    return MachineRanges(
        name=name,
        reducer_ratio=float(m.reducer_ratio),
        max_pilot_Pa=MAX_PILOT_PA,
        max_motor_speed_rad_per_s=float(m.inverter["speed_limit"]),
        signals={n: token_of_name(n) or "" for n in names},
    )
