"""Text that may be stored: no NUL, bounded sizes; and bounds on free-form JSON documents.

PostgreSQL's ``text`` and ``jsonb`` cannot hold the NUL character (``\\x00``; the insert
fails with a 500), SQLite would store it silently, so every string that reaches the database
is refused with a 422 naming its field when it contains one:

    description: SafeText = Field("", max_length=4000)

``check_document(value, section_keys)`` walks a JSON document (a campaign) *before* pydantic
validates its fields and raises ``FieldError`` naming the dotted field (``limits.x.y``,
``campaign.description``) of the first of these it meets:

=================================  =========================================================
NUL in a string or a key           ``must not contain NUL characters``
a string longer than ``MAX_TEXT``  4,000 characters (``campaign.description``'s own bound)
a key longer than ``MAX_KEY``      128 characters
more keys in one table than        ``MAX_TABLE_KEYS`` (1,000; ``section_keys`` may lower it
                                   per section, e.g. ``limits``: 64)
a list longer than ``MAX_LIST``    1,000 items (a test's ``steps`` and ``assessments``)
nesting deeper than ``MAX_DEPTH``  8 levels
more values than ``MAX_VALUES``    20,000 in the whole document
=================================  =========================================================

The request body limit (``hils.app.core.body_limit``, 1 MiB) bounds the bytes; these bound what
one accepted body may make the server store and walk.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any

from pydantic import AfterValidator

from hils.app.core.errors import FieldError

NUL = "\x00"
NUL_MESSAGE = "must not contain NUL characters"
MAX_TEXT = 4000
MAX_KEY = 128
MAX_TABLE_KEYS = 1000
MAX_LIST = 1000
MAX_DEPTH = 8
MAX_VALUES = 20_000


def no_nul(value: str) -> str:
    """The pydantic validator: ``value`` unchanged, or ValueError if it holds a NUL."""
    if NUL in value:
        raise ValueError(NUL_MESSAGE)
    return value


SafeText = Annotated[str, AfterValidator(no_nul)]


def _error(path: list[str | int], reason: str) -> FieldError:
    field = ".".join(str(p) for p in path) or "body"
    return FieldError(field, reason, loc=["body", *path])


def check_document(doc: Any, section_keys: Mapping[str, int] | None = None) -> None:
    """Raise ``FieldError`` for the first bound ``doc`` breaks (the table above)."""
    limits = dict(section_keys or {})
    count = 0
    # iterative walk: a deeply nested body cannot exhaust the stack
    stack: list[tuple[Any, list[str | int]]] = [(doc, [])]
    while stack:
        value, path = stack.pop()
        count += 1
        if count > MAX_VALUES:
            raise _error([], f"too many values in the document (at most {MAX_VALUES:,})")
        if len(path) > MAX_DEPTH:
            raise _error(path, f"nested deeper than {MAX_DEPTH} levels")
        if isinstance(value, str):
            if NUL in value:
                raise _error(path, NUL_MESSAGE)
            if len(value) > MAX_TEXT:
                raise _error(path, f"text longer than {MAX_TEXT:,} characters ({len(value):,})")
        elif isinstance(value, Mapping):
            most = limits.get(str(path[0]), MAX_TABLE_KEYS) if len(path) == 1 else MAX_TABLE_KEYS
            if len(value) > most:
                raise _error(path, f"more than {most:,} keys ({len(value):,})")
            children: list[tuple[Any, list[str | int]]] = []
            for key, item in value.items():
                key = str(key)
                if NUL in key:
                    raise _error([*path, key.replace(NUL, "\\x00")], f"key {NUL_MESSAGE}")
                if len(key) > MAX_KEY:
                    raise _error([*path, key[:40] + "..."], f"key longer than {MAX_KEY} characters")
                children.append((item, [*path, key]))
            stack.extend(reversed(children))  # the first key is checked first
        elif isinstance(value, list | tuple):
            if len(value) > MAX_LIST:
                raise _error(path, f"more than {MAX_LIST:,} items ({len(value):,})")
            stack.extend((value[i], [*path, i]) for i in reversed(range(len(value))))
