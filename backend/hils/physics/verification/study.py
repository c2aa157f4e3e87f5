"""The paper's stability study (paper 2.2, Figs. 5-7): monolithic vs co-simulation.

Both schemes (``Simulation``, the monolithic Newmark step, and ``CoSimulation``, rigid body and
hydraulics exchanging every step) run the duty cycle at each step size from the same initial
state, and each is compared with a fine reference: the monolithic Newmark step at 0.05 ms.

Why that reference and not the Radau solution of ``reference_ode``: it is the same model, it is
second-order convergent against Radau (tests/integration/test_convergence.py: 0.0023 % at 0.5 ms,
so about 2e-5 % at 0.05 ms, five orders below the errors studied here), it costs ~6 s for the
16 s cycle where Radau costs ~40 s, and every step size of the study is a multiple of it, so
errors are taken at each run's own samples without interpolation.

Errors: max and RMS over the run's samples of ``|x - x_ref|`` relative to the signal's range
over the reference run, for the three cylinder strokes and the shaft (load) torque. A run that
diverges is flagged, and its errors are over the part before it diverged.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..model.cycle import Cycle
from ..model.machine import Machine
from ..simulation import Simulation, Trace
from ..solver.newmark import NewmarkSettings
from .cosim import CoSimulation

SCHEMES = ("monolithic", "cosim")
COMPARED = ("boom_stroke_m", "arm_stroke_m", "bucket_stroke_m", "shaft_torque_Nm")
STROKES = COMPARED[:3]
DEFAULT_DTS = (1e-4, 1e-3, 1e-2, 1.5e-2)
REFERENCE_DT = 5e-5
ACCURATE = 0.04  # the paper's +-4 % (Figs. 5-6)


@dataclass
class RunResult:
    """One scheme at one step size against the reference."""

    scheme: str
    dt: float
    completed: bool
    t_end: float
    wall_s: float
    max_err: dict[str, float]  # signal -> max |e| / range
    rms_err: dict[str, float]
    trace: Trace

    @property
    def diverged(self) -> bool:
        return not self.completed

    @property
    def worst(self) -> float:
        """Largest max error over the compared signals (inf if the run diverged)."""
        return math.inf if self.diverged else max(self.max_err.values())

    @property
    def accurate(self) -> bool:
        return self.worst <= ACCURATE


@dataclass
class StabilityStudy:
    machine: str
    cycle: str
    duration_s: float
    reference_dt: float
    reference: Trace
    ranges: dict[str, float]
    reference_wall_s: float
    coupling: str = "jacobi"
    results: list[RunResult] = field(default_factory=list)

    def result(self, scheme: str, dt: float) -> RunResult:
        for r in self.results:
            if r.scheme == scheme and math.isclose(r.dt, dt, rel_tol=1e-9):
                return r
        raise KeyError((scheme, dt))


def _errors(
    tr: Trace, ref: Trace, ref_dt: float, ranges: dict[str, float]
) -> tuple[dict[str, float], dict[str, float]]:
    t = tr["time_s"]
    k = np.rint(t / ref_dt).astype(np.int64)
    sel = (k < len(ref["time_s"])) & (np.abs(t - k * ref_dt) < 1e-3 * ref_dt)
    mx, rms = {}, {}
    for s in COMPARED:
        e = (tr[s][sel] - ref[s][k[sel]]) / ranges[s]
        if e.size == 0 or not np.all(np.isfinite(e)):
            mx[s], rms[s] = math.inf, math.inf
            continue
        mx[s] = float(np.max(np.abs(e)))
        rms[s] = float(np.sqrt(np.mean(e * e)))
    return mx, rms


def run_scheme(
    machine: Machine,
    cycle: Cycle,
    scheme: str,
    dt: float,
    duration_s: float,
    coupling: str = "jacobi",
) -> tuple[Trace, float]:
    """Trace of one scheme at one step and its wall time [s]."""
    settings = NewmarkSettings(dt)
    sim: Simulation | CoSimulation
    if scheme == "monolithic":
        sim = Simulation(machine, settings, cycle=cycle)
    elif scheme == "cosim":
        sim = CoSimulation(machine, settings, cycle=cycle, coupling=coupling)
    else:
        raise ValueError(f"scheme must be one of {SCHEMES} (got {scheme!r})")
    t0 = time.perf_counter()
    tr = sim.run(duration_s)
    return tr, time.perf_counter() - t0


def stability_study(
    machine: Machine,
    cycle: Cycle,
    dts: dict[str, tuple[float, ...]] | tuple[float, ...] = DEFAULT_DTS,
    duration_s: float | None = None,
    reference_dt: float = REFERENCE_DT,
    coupling: str = "jacobi",
) -> StabilityStudy:
    """Reference once, then every scheme at every step (``dts`` per scheme or shared)."""
    dur = cycle.duration_s if duration_s is None else float(duration_s)
    per_scheme = dts if isinstance(dts, dict) else {s: tuple(dts) for s in SCHEMES}
    for s, ds in per_scheme.items():
        if s not in SCHEMES:
            raise ValueError(f"unknown scheme {s!r}")
        for dt in ds:
            if abs(dt / reference_dt - round(dt / reference_dt)) > 1e-6:
                raise ValueError(f"dt {dt} s is not a multiple of the reference step")
    ref, ref_wall = run_scheme(machine, cycle, "monolithic", reference_dt, dur)
    if not ref.completed:
        raise RuntimeError("the reference run diverged")
    ranges = {s: float(np.ptp(ref[s])) or 1.0 for s in COMPARED}
    st = StabilityStudy(
        machine.name, cycle.name, dur, reference_dt, ref, ranges, ref_wall, coupling
    )
    for scheme, ds in per_scheme.items():
        for dt in sorted(ds):
            tr, wall = run_scheme(machine, cycle, scheme, dt, dur, coupling)
            mx, rms = _errors(tr, ref, reference_dt, ranges)
            st.results.append(
                RunResult(scheme, dt, tr.completed, float(tr["time_s"][-1]), wall, mx, rms, tr)
            )
    return st


# ---------------------------------------------------------------------- outputs
def _short(signal: str) -> str:
    return signal.replace("_stroke_m", "").replace("shaft_torque_Nm", "torque")


def write_csv(st: StabilityStudy, path: Path) -> None:
    head = ["scheme", "dt_ms", "diverged", "t_end_s", "wall_s"]
    for s in COMPARED:
        head += [f"{_short(s)}_max_pct", f"{_short(s)}_rms_pct"]
    head.append("within_4pct")
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        for r in st.results:
            row: list[object] = [
                r.scheme,
                f"{r.dt * 1e3:g}",
                int(r.diverged),
                f"{r.t_end:.4f}",
                f"{r.wall_s:.3f}",
            ]
            for s in COMPARED:
                row += [f"{100 * r.max_err[s]:.6g}", f"{100 * r.rms_err[s]:.6g}"]
            row.append(int(r.accurate))
            w.writerow(row)


def format_markdown(st: StabilityStudy) -> str:
    head = ["scheme", "dt [ms]"]
    for s in COMPARED:
        head += [f"{_short(s)} max %", f"{_short(s)} rms %"]
    head += ["diverged", "within 4 %"]
    lines = [
        f"# Stability study: {st.machine}, {st.cycle}, {st.duration_s:g} s",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in st.results:
        cells = [r.scheme, f"{r.dt * 1e3:g}"]
        for s in COMPARED:
            cells += [f"{100 * r.max_err[s]:.3g}", f"{100 * r.rms_err[s]:.3g}"]
        cells.append(f"yes, at {r.t_end:.3f} s" if r.diverged else "no")
        cells.append("yes" if r.accurate else "no")
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        f"Reference: monolithic Newmark at {st.reference_dt * 1e3:g} ms "
        f"({st.reference_wall_s:.1f} s wall). Errors: max and RMS over each run's samples, "
        "relative to the signal's range over the reference run; for a diverged run, over the "
        "part before it diverged. Co-simulation: rigid body and hydraulics in two Newmark "
        f"solvers exchanging strokes/velocities and cylinder forces every step ({st.coupling}, "
        "zero-order hold). Ranges: "
        + ", ".join(f"{_short(s)} {st.ranges[s]:.4g}" for s in COMPARED)
        + " (m, N m).",
    ]
    return "\n".join(lines) + "\n"


def plot_png(st: StabilityStudy, path: Path) -> None:
    """Strokes over the run: reference vs each dt, one panel per scheme."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    schemes = [s for s in SCHEMES if any(r.scheme == s for r in st.results)]
    fig, axes = plt.subplots(
        2,
        len(schemes),
        figsize=(7.5 * len(schemes), 8.0),
        sharex=True,
        sharey="row",
        squeeze=False,
        gridspec_kw={"height_ratios": (3, 2)},
    )
    ref = st.reference
    lo = min(float(np.min(ref[s])) for s in STROKES)
    hi = max(float(np.max(ref[s])) for s in STROKES)
    pad = 0.08 * (hi - lo)
    dts = sorted({r.dt for r in st.results})
    colors = dict(zip(dts, plt.cm.viridis(np.linspace(0.0, 0.85, len(dts))), strict=True))
    styles = dict(zip(STROKES, ("-", "--", ":"), strict=True))
    for ax, scheme in zip(axes[0], schemes, strict=True):
        for s in STROKES:
            ax.plot(ref["time_s"], ref[s], color="black", lw=2.4, ls=styles[s], alpha=0.35)
        for r in (r for r in st.results if r.scheme == scheme):
            t = r.trace["time_s"]
            for s in STROKES:
                ax.plot(t, r.trace[s], color=colors[r.dt], lw=1.1, ls=styles[s])
            if r.diverged:
                for s in STROKES:
                    y = float(np.clip(r.trace[s][-1], lo - pad, hi + pad))
                    ax.plot(t[-1], y, "x", color=colors[r.dt], ms=9, mew=2)
        ax.set_title(f"{scheme}" + (f" ({st.coupling})" if scheme == "cosim" else ""))
        ax.set_xlim(0.0, st.duration_s)
        ax.set_ylim(lo - pad, hi + pad)
        ax.grid(alpha=0.3)
    # error row: worst stroke error against the reference at each sample [mm]
    k_ref = len(ref["time_s"])
    for ax, scheme in zip(axes[1], schemes, strict=True):
        for r in (r for r in st.results if r.scheme == scheme):
            t = r.trace["time_s"]
            k = np.rint(t / st.reference_dt).astype(np.int64)
            ok = k < k_ref
            e = np.max([np.abs(r.trace[s][ok] - ref[s][k[ok]]) for s in STROKES], axis=0)
            ax.semilogy(t[ok], np.maximum(1e3 * e, 1e-4), color=colors[r.dt], lw=1.0)
            if r.diverged:
                ax.plot(t[ok][-1], max(1e3 * e[-1], 1e-4), "x", color=colors[r.dt], ms=9, mew=2)
        ax.set_ylim(1e-4, 1e3)
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3, which="major")
    axes[0][0].set_ylabel("cylinder stroke [m]")
    axes[1][0].set_ylabel("worst stroke error [mm]")
    handles = [plt.Line2D([], [], color="black", lw=2.4, alpha=0.35, label="reference")]
    for dt in dts:
        handles.append(plt.Line2D([], [], color=colors[dt], lw=1.5, label=f"dt {dt * 1e3:g} ms"))
    for s in STROKES:
        handles.append(plt.Line2D([], [], color="gray", ls=styles[s], label=_short(s)))
    handles.append(
        plt.Line2D([], [], color="gray", marker="x", ls="", ms=8, mew=2, label="diverged")
    )
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False)
    fig.suptitle(
        f"Cylinder strokes, {st.machine} / {st.cycle}: reference (monolithic "
        f"{st.reference_dt * 1e3:g} ms) vs each step"
    )
    fig.tight_layout(rect=(0, 0.05, 1, 0.97))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_study(st: StabilityStudy, out_dir: Path) -> dict[str, Path]:
    """stability.csv, stability.md and stability.png in ``out_dir`` (created)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {k: out_dir / f"stability.{k}" for k in ("csv", "md", "png")}
    write_csv(st, paths["csv"])
    paths["md"].write_text(format_markdown(st))
    plot_png(st, paths["png"])
    return paths
