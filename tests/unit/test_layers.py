"""The package's layering, checked over every import statement (function-local ones too).

app -> realtime -> bench -> physics, with ``timing`` (clocks, latency histograms, host checks)
neutral beside physics: the physics imports nothing of the rest, bench and realtime share only
timing code, nothing below the app imports the app, and only the command line (``cli``,
``__main__``, ``warm_up``) sits above everything. A rule broken in a function body (where a
lazy import would hide it from a module-level scan) fails here with the file and line.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "backend" / "hils"

# layer -> the layers its modules may import ("hils" is the package's own __init__: version)
ALLOWED: dict[str, set[str]] = {
    "physics": {"physics"},
    "timing": {"timing"},
    "traces": set(),
    "model_names": {"physics"},  # the shipped machines and cycles, with "did you mean" lists
    "bench": {"bench", "physics", "timing"},
    "realtime": {"realtime", "bench", "physics", "timing", "traces", "model_names", "hils"},
    "assessment": {
        "assessment",
        "realtime",
        "bench",
        "physics",
        "timing",
        "traces",
        "model_names",
        "hils",
    },
    "fielddata": {"fielddata", "physics", "traces", "model_names", "hils"},
    "calibration": {
        "calibration",
        "fielddata",
        "studies",
        "assessment",
        "realtime",
        "bench",
        "physics",
        "timing",
        "traces",
        "model_names",
        "hils",
    },
    "studies": {
        "studies",
        "assessment",
        "realtime",
        "bench",
        "physics",
        "timing",
        "traces",
        "model_names",
        "hils",
    },
    "app": {
        "app",
        "calibration",
        "fielddata",
        "studies",
        "assessment",
        "realtime",
        "bench",
        "physics",
        "timing",
        "traces",
        "model_names",
        "hils",
    },
    "warm_up": {"physics", "bench", "timing"},
    "cli": {
        "app",
        "calibration",
        "fielddata",
        "studies",
        "assessment",
        "realtime",
        "bench",
        "physics",
        "timing",
        "traces",
        "model_names",
        "warm_up",
        "hils",
    },
    "__main__": {"cli"},
    "hils": set(),
}


def _module_of(path: Path) -> tuple[str, str]:
    """(dotted module, dotted package it resolves relative imports against)."""
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    if parts[-1] == "__init__":
        mod = ".".join(parts[:-1])
        return mod, mod
    mod = ".".join(parts)
    return mod, mod.rsplit(".", 1)[0]


def _layer(dotted: str) -> str:
    parts = dotted.split(".")
    return parts[1] if len(parts) > 1 else "hils"


def _imports(path: Path, source: str | None = None) -> list[tuple[int, str]]:
    """(line, absolute dotted target) of every import of the package in ``path`` (or in
    ``source`` as if it were that file)."""
    _mod, pkg = _module_of(path)
    text = path.read_text(encoding="utf-8") if source is None else source
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(text, str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
                # `from . import x` names sub-modules: each is its own target
                found += [(node.lineno, f"{target}.{a.name}") for a in node.names]
            elif node.module:
                found.append((node.lineno, node.module))
    return [(line, t) for line, t in found if t == "hils" or t.startswith("hils.")]


MODULES = sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def test_every_layer_has_a_rule() -> None:
    layers = {_layer(_module_of(p)[0]) for p in MODULES}
    assert layers <= set(ALLOWED), f"add a rule for {sorted(layers - set(ALLOWED))}"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_follow_the_layers(path: Path) -> None:
    mod, _pkg = _module_of(path)
    own = _layer(mod)
    wrong = [
        f"{path.relative_to(PACKAGE.parent)}:{line} imports {target} ({_layer(target)})"
        for line, target in _imports(path)
        if _layer(target) != own and _layer(target) not in ALLOWED[own]
    ]
    assert not wrong, f"layer {own} may import only {sorted(ALLOWED[own])}:\n" + "\n".join(wrong)


def test_the_check_sees_function_local_imports() -> None:
    """The scan walks function bodies: a lazy import of the app from the physics is found
    (parsed as if it were a physics module; nothing is written into the package, whose
    source hash keys the compiled-code cache)."""
    probe = PACKAGE / "physics" / "probe.py"
    lazy = "def f():\n    from ..app import main\n    from .. import bench\n    return main\n"
    assert _imports(probe, lazy) == [(2, "hils.app.main"), (3, "hils.bench")]
