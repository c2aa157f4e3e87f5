"""Reading the host's ``/proc`` and ``/sys`` for the real-time host check, surviving absence.

Every read goes through ``HostFiles`` so that a test can point it at a fake (or empty) root, and
so that a missing or unreadable file (containers, other kernels, no permission) is ``None``,
never an exception. The parsers below take the text and return plain values; they raise nothing
for well-formed kernel output and return ``None``/empty for what they cannot parse.

Formats (Linux, see proc(5) and the kernel's Documentation/admin-guide):
- CPU lists (``/sys/devices/system/cpu/online``, ``isolated``, ``*_affinity_list``,
  ``Cpus_allowed_list``): ``"0-3,8,10-11"``; an empty string is the empty set.
- CPU masks (``/proc/irq/default_smp_affinity``): hexadecimal, comma-separated 32-bit words,
  most significant first (``"00000000,00000003"``).
- ``/proc/stat`` ``cpuN`` lines: user nice system idle iowait irq softirq steal guest guest_nice,
  in clock ticks (``os.sysconf("SC_CLK_TCK")``, 100 per second on Linux).
- ``/proc/interrupts``: a header of CPU names, then per line ``NAME: count_cpu0 count_cpu1 ...
  description``; named lines (``LOC``, ``RES``, ...) may have fewer columns (``ERR: 0``).
- ``/proc/self/status`` ``CapEff``: the effective capability set as a 64-bit hex number, bit
  ``n`` = capability ``n`` (``CAP_IPC_LOCK`` = 14, ``CAP_SYS_NICE`` = 23, capability(7)).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

CAP_IPC_LOCK = 14  # capability(7): mlock/mlockall beyond RLIMIT_MEMLOCK
CAP_SYS_NICE = 23  # capability(7): SCHED_FIFO/RR beyond RLIMIT_RTPRIO, any CPU affinity
STAT_FIELDS = ("user", "nice", "system", "idle", "iowait", "irq", "softirq", "steal")
PF_KTHREAD = 0x00200000  # <linux/sched.h>: the task is a kernel thread (/proc/PID/stat flags)
SCHED_POLICY_NAMES = {
    0: "SCHED_OTHER",
    1: "SCHED_FIFO",
    2: "SCHED_RR",
    3: "SCHED_BATCH",
    5: "SCHED_IDLE",
    6: "SCHED_DEADLINE",
    7: "SCHED_EXT",
}
REALTIME_POLICIES = (1, 2)  # SCHED_FIFO, SCHED_RR


class HostFiles:
    """Read-only view of the host's files under ``root`` (default ``/``).

    ``read("/proc/cmdline")`` reads ``<root>/proc/cmdline``: stripped text, or ``None`` when it
    is missing or unreadable. ``listdir`` returns the sorted names, or ``None``.
    """

    def __init__(self, root: str | Path = "/") -> None:
        self.root = Path(root)

    def path(self, name: str) -> Path:
        return self.root / name.lstrip("/")

    def read(self, name: str) -> str | None:
        try:
            return self.path(name).read_text(errors="replace").strip()
        except (OSError, ValueError):
            return None

    def listdir(self, name: str) -> list[str] | None:
        try:
            return sorted(os.listdir(self.path(name)))
        except OSError:
            return None

    def exists(self, name: str) -> bool:
        try:
            return self.path(name).exists()
        except OSError:
            return False


def parse_cpu_list(text: str | None) -> set[int] | None:
    """``"0-2,5"`` -> ``{0, 1, 2, 5}``; ``""`` -> empty set; ``None`` or garbage -> ``None``."""
    if text is None:
        return None
    cpus: set[int] = set()
    for part in text.replace("\n", ",").split(","):
        part = part.strip()
        if not part:
            continue
        if ":" in part:  # the range/group:stride form of the kernel command line ("0-7:2/4")
            part = part.split(":", 1)[0]
        try:
            if "-" in part:
                low, high = (int(x) for x in part.split("-", 1))
                cpus.update(range(low, high + 1))
            else:
                cpus.add(int(part))
        except ValueError:
            return None
    return cpus


def format_cpu_list(cpus: set[int] | list[int] | None) -> str:
    """``{0, 1, 2, 5}`` -> ``"0-2,5"`` (``"none"`` for the empty set, ``"?"`` for ``None``)."""
    if cpus is None:
        return "?"
    ordered = sorted(cpus)
    if not ordered:
        return "none"
    parts: list[str] = []
    start = prev = ordered[0]
    for c in [*ordered[1:], None]:
        if c is not None and c == prev + 1:
            prev = c
            continue
        parts.append(str(start) if start == prev else f"{start}-{prev}")
        if c is not None:
            start = prev = c
    return ",".join(parts)


def parse_cpu_mask(text: str | None) -> set[int] | None:
    """Hex CPU mask (``"00000000,00000003"``) -> set of CPUs; ``None`` when unparsable."""
    if text is None:
        return None
    try:
        value = int(text.replace(",", "").strip() or "0", 16)
    except ValueError:
        return None
    return {bit for bit in range(value.bit_length()) if value >> bit & 1}


def bracketed_choice(text: str | None) -> str | None:
    """The selected word of a sysfs choice list: ``"always [madvise] never"`` -> ``"madvise"``
    (the text itself when nothing is bracketed)."""
    if text is None:
        return None
    if "[" in text and "]" in text:
        return text[text.index("[") + 1 : text.index("]")]
    return text.strip()


def kernel_cmdline_args(text: str | None) -> dict[str, str]:
    """Kernel command line -> ``{key: value}`` (a flag without ``=`` maps to ``""``; the last of
    repeated keys wins; everything after ``--`` belongs to init and is ignored)."""
    args: dict[str, str] = {}
    for word in (text or "").split():
        if word == "--":
            break
        key, _, value = word.partition("=")
        args[key] = value
    return args


def isolcpus_cpus(value: str) -> set[int]:
    """CPUs of an ``isolcpus=`` value, with or without flags (``managed_irq,domain,1-3``)."""
    words = [w for w in value.split(",") if w and not w[0].isalpha()]
    return parse_cpu_list(",".join(words)) or set()


def parse_proc_stat_cpu(text: str | None) -> dict[str, dict[str, int]]:
    """``/proc/stat`` -> ``{"cpu": {...}, "cpu0": {...}, ...}`` with ``STAT_FIELDS`` in ticks."""
    out: dict[str, dict[str, int]] = {}
    for line in (text or "").splitlines():
        words = line.split()
        if not words or not words[0].startswith("cpu"):
            continue
        try:
            values = [int(x) for x in words[1 : 1 + len(STAT_FIELDS)]]
        except ValueError:
            continue
        out[words[0]] = dict(zip(STAT_FIELDS, values, strict=False))
    return out


@dataclass(frozen=True)
class InterruptLine:
    """One line of ``/proc/interrupts``: per-CPU counts (index = CPU column) and its name."""

    name: str  # IRQ number or mnemonic (LOC, RES, CAL, ...)
    counts: tuple[int, ...]
    description: str

    def on(self, cpu_column: int) -> int:
        return self.counts[cpu_column] if 0 <= cpu_column < len(self.counts) else 0


def parse_interrupts(text: str | None) -> tuple[list[int], dict[str, InterruptLine]]:
    """``/proc/interrupts`` -> (CPU numbers of the columns, ``{name: InterruptLine}``)."""
    lines = (text or "").splitlines()
    if not lines:
        return [], {}
    columns = [int(w[3:]) for w in lines[0].split() if w.startswith("CPU") and w[3:].isdigit()]
    out: dict[str, InterruptLine] = {}
    for line in lines[1:]:
        name, sep, rest = line.partition(":")
        if not sep:
            continue
        words = rest.split()
        counts: list[int] = []
        for w in words[: len(columns)]:
            if not w.isdigit():
                break
            counts.append(int(w))
        description = " ".join(words[len(counts) :])
        out[name.strip()] = InterruptLine(name.strip(), tuple(counts), description)
    return columns, out


def status_field(text: str | None, key: str) -> str | None:
    """Value of ``Key:`` in a ``/proc/PID/status`` text, or ``None``."""
    for line in (text or "").splitlines():
        k, sep, value = line.partition(":")
        if sep and k.strip() == key:
            return value.strip()
    return None


def parse_capabilities(hex_text: str | None) -> int | None:
    """``CapEff`` hex -> integer bit set, ``None`` when unparsable."""
    if hex_text is None:
        return None
    try:
        return int(hex_text, 16)
    except ValueError:
        return None


def has_capability(capabilities: int | None, cap: int) -> bool | None:
    return None if capabilities is None else bool(capabilities >> cap & 1)


@dataclass(frozen=True)
class TaskStat:
    """What ``/proc/PID/task/TID/stat`` says of one thread."""

    tid: int
    comm: str
    kernel_thread: bool
    rt_priority: int
    policy: int

    @property
    def policy_name(self) -> str:
        return SCHED_POLICY_NAMES.get(self.policy, f"policy {self.policy}")


def parse_task_stat(tid: int, text: str | None) -> TaskStat | None:
    """Parse a ``stat`` line (proc(5): field 9 flags, 40 rt_priority, 41 policy); the command
    name sits in parentheses and may itself contain spaces and parentheses."""
    if not text:
        return None
    left, right = text.find("("), text.rfind(")")
    if left < 0 or right < left:
        return None
    rest = text[right + 2 :].split()  # rest[0] is field 3 (state): field n -> rest[n - 3]
    try:
        flags, rt_priority, policy = int(rest[6]), int(rest[37]), int(rest[38])
    except (IndexError, ValueError):
        return None
    return TaskStat(tid, text[left + 1 : right], bool(flags & PF_KTHREAD), rt_priority, policy)


def format_bytes(n: int | None) -> str:
    """Binary-prefixed size (``8 MiB``); ``unlimited`` for ``RLIM_INFINITY`` (-1)."""
    if n is None:
        return "?"
    if n < 0:
        return "unlimited"
    value = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024:
            return f"{value:.4g} {unit}"
        value /= 1024
    return f"{value:.4g} TiB"
