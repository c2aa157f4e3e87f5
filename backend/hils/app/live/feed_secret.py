"""The embedded feed's per-start token: ``hils serve`` writes it (a 0600 file in a private
0700 directory), the console reads it (``HILS_LIVE_FEED_SECRET_FILE``) and so does every local
gateway (``hils live gateway --feed-secret-file``). A new token at every start: a gateway of an
earlier start cannot read the feed."""

from __future__ import annotations

import contextlib
import os
import secrets
import tempfile
from pathlib import Path

FILE_NAME = "live-feed.token"
TOKEN_BYTES = 32


def write_feed_secret() -> Path:
    """A fresh token in a new private directory; returns the file's path."""
    directory = Path(tempfile.mkdtemp(prefix="hils-live-"))  # mode 0700
    path = directory / FILE_NAME
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(secrets.token_urlsafe(TOKEN_BYTES))
    return path


def read_feed_token(path: Path | None) -> str | None:
    """The token of ``path`` (None: no feed; an empty file is refused)."""
    if path is None:
        return None
    token = Path(path).read_text().strip()
    if not token:
        raise ValueError(f"live feed secret file {path} is empty")
    return token


def remove_feed_secret(path: Path) -> None:
    """The file and its private directory (at the server's end)."""
    path.unlink(missing_ok=True)
    with contextlib.suppress(OSError):  # not empty: leave it
        path.parent.rmdir()
