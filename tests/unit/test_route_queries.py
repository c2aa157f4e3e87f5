"""The SQL of users, sessions and campaigns lives in their store modules (``user_store``,
``auth_store``, ``campaign_store``), not in the route modules: scanned from the source."""

from __future__ import annotations

import ast
from pathlib import Path

import hils.app.routes

ROUTES_DIR = Path(hils.app.routes.__file__).parent
STORE_TABLES = {"User", "AuthToken", "Campaign"}  # hils.app.core.tables classes the stores own
STATEMENTS = {"select", "insert", "update", "delete"}  # sqlalchemy's statement constructors
SESSION_CALLS = {"execute", "scalar", "scalars", "get", "add", "add_all", "delete", "merge"}


def _table_names(tree: ast.Module) -> set[str]:
    """The local names of the store tables imported from ``hils.app.core.tables``."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").endswith("tables"):
            names |= {a.asname or a.name for a in node.names if a.name in STORE_TABLES}
    return names


def _mentions(node: ast.AST, names: set[str]) -> bool:
    return any(isinstance(n, ast.Name) and n.id in names for n in ast.walk(node))


def store_queries(source: str) -> list[str]:
    """Each query of (or row made for) a store table in ``source``: ``line: code``."""
    tree = ast.parse(source)
    tables = _table_names(tree)
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        statement = isinstance(f, ast.Name) and f.id in STATEMENTS
        row = isinstance(f, ast.Name) and f.id in tables
        session = isinstance(f, ast.Attribute) and f.attr in SESSION_CALLS
        if row or ((statement or session) and _mentions(node, tables)):
            found.append(f"{node.lineno}: {ast.unparse(node)}")
    return found


def test_the_scan_finds_queries():
    source = (
        "from sqlalchemy import select, update\n"
        "from ..tables import AuthToken, Run, User\n"
        "from ..tables import Campaign as CampaignRow\n"
        "a = db.scalar(select(User).where(User.username == name))\n"
        "db.execute(update(AuthToken).values(revoked_at=None))\n"
        "db.get(CampaignRow, 1)\n"
        "db.add(AuthToken(user_id=1))\n"
        "b = db.get(Run, 'x')\n"
        "@router.delete('/x')\n"
        "def f(user: User) -> None: ...\n"
    )
    lines = [q.split(":")[0] for q in store_queries(source)]
    assert sorted(set(lines)) == ["4", "5", "6", "7"]


def test_route_modules_leave_user_session_and_campaign_sql_to_the_stores():
    modules = sorted(ROUTES_DIR.glob("*.py"))
    assert {"auth.py", "campaigns.py", "users.py", "runs.py"} <= {p.name for p in modules}
    found = {p.name: store_queries(p.read_text()) for p in modules}
    assert {name: q for name, q in found.items() if q} == {}
