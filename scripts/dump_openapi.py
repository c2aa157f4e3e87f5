"""Write the console's OpenAPI schema (what the frontend's API types are generated from).

    python scripts/dump_openapi.py [OUT]        # default: frontend/openapi.json
    python scripts/dump_openapi.py --check      # exit 1 when frontend/openapi.json is stale

The app is built with throw-away test settings (a temporary data directory, no frontend, no
admin password): building the schema runs no lifespan, so nothing is migrated, seeded or
started. The output is stable (keys in FastAPI's order, two-space indent, one final newline),
so regenerating an unchanged API leaves the file byte for byte the same.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO / "frontend" / "openapi.json"


def openapi_text() -> str:
    """The schema as the text written to ``frontend/openapi.json``."""
    sys.path.insert(0, str(REPO / "backend"))
    from hils.app.core.settings import Settings
    from hils.app.main import create_app

    with tempfile.TemporaryDirectory(prefix="hils-openapi-") as tmp:
        data = Path(tmp) / "data"
        settings = Settings(
            data_dir=data,
            runs_dir=data / "runs",
            viser_port=0,
            frontend_dir=Path(tmp) / "no-frontend",
            bench_can_port=None,
            seed_demo_campaigns=False,
        )
        schema = create_app(settings).openapi()
    return json.dumps(schema, indent=2, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--check", action="store_true", help="compare, do not write")
    args = ap.parse_args(argv)
    text = openapi_text()
    if args.check:
        current = args.out.read_text(encoding="utf-8") if args.out.exists() else ""
        if current != text:
            print(f"{args.out} is stale: run `make openapi` (or npm run gen:api)", file=sys.stderr)
            return 1
        print(f"{args.out} is up to date")
        return 0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if not args.out.exists() or args.out.read_text(encoding="utf-8") != text:
        args.out.write_text(text, encoding="utf-8")
    print(f"wrote {args.out} ({len(text)} characters)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
