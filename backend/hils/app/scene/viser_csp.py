"""The hashes of the scripts viser's client runs, for a Content-Security-Policy without
``'unsafe-inline'`` scripts at ``/viser/``.

viser 1.1's client build is one ``index.html`` whose single inline ``<script>`` (the loader)
carries the application packed in ``data-p`` (base-88 text of a zstd frame, ``data-ss`` bytes of
CSS followed by ``data-cs`` bytes of JavaScript). The loader decompresses it with a small zstd
WebAssembly module (so the page needs ``'wasm-unsafe-eval'``), then appends a ``<style>`` with
the CSS and an inline ``<script type="module">`` with the JavaScript. CSP hash sources match
the text of inline scripts however they were inserted, so the policy lists exactly two:

* ``sha256(loader text)``: the characters between ``<script ...>`` and ``</script>``;
* ``sha256(application text)``: what the loader's ``TextDecoder`` gives (UTF-8, replacement
  characters for invalid bytes, a leading byte-order mark removed), encoded as UTF-8.

The same unpacking here, in Python: the base-88 alphabet and grouping are the loader's own
(5 characters -> 4 bytes big-endian, a trailing group of r characters -> r - 1 bytes), zstd by
the ``zstandard`` package (viser depends on it). ``viser_script_hashes(index_html)`` returns
the two ``'sha256-...'`` sources, or raises ``ValueError`` when the build does not have that
shape (another viser version): the caller then falls back to ``'unsafe-inline'`` and says so.
"""

from __future__ import annotations

import base64
import hashlib
import html
import re
from functools import lru_cache
from pathlib import Path

import zstandard

# the loader's alphabet (``const A=...`` in the build; checked against it below)
BASE88_ALPHABET = (
    "!#$%()*+,-./0123456789:;=?@ABCDEFGHIJKLMNOPQRSTUVWXYZ[\\]^_abcdefghijklmnopqrstuvwxyz{|}~"
)
_SCRIPT_RE = re.compile(r"<script(?P<attrs>[^>]*)>(?P<text>.*?)</script>", re.S)
_ATTR_RE = re.compile(r'data-(?P<name>[a-z]+)="(?P<value>[^"]*)"')
_BOM = "\ufeff"
MAX_UNPACKED_BYTES = 64 * 1024 * 1024  # the client is ~3 MB unpacked; a bound, not a guess


def base88_decode(text: str) -> bytes:
    """The loader's ``de()``: 5 characters -> 4 bytes (big-endian), a tail of r -> r - 1."""
    index = {c: i for i, c in enumerate(BASE88_ALPHABET)}
    out = bytearray()
    full = len(text) - len(text) % 5
    for i in range(0, full, 5):
        v = 0
        for c in text[i : i + 5]:
            v = v * 88 + index[c]
        out += (v & 0xFFFFFFFF).to_bytes(4, "big")
    tail = text[full:]
    if tail:
        v = 0
        for c in tail:
            v = v * 88 + index[c]
        out += (v % 256 ** (len(tail) - 1)).to_bytes(len(tail) - 1, "big")
    return bytes(out)


def _sha256_source(text: str) -> str:
    digest = hashlib.sha256(text.encode("utf-8")).digest()
    return f"'sha256-{base64.b64encode(digest).decode('ascii')}'"


def viser_script_hashes(index_html: str) -> tuple[str, str]:
    """``('sha256-<loader>', 'sha256-<application>')`` of viser's client page."""
    scripts = _SCRIPT_RE.findall(index_html)
    if len(scripts) != 1:
        raise ValueError(f"expected one inline script in viser's index.html, found {len(scripts)}")
    attrs, loader = scripts[0]
    data = {m["name"]: html.unescape(m["value"]) for m in _ATTR_RE.finditer(attrs)}
    if not {"p", "ss", "cs"} <= data.keys():
        raise ValueError("viser's loader script has no data-p/data-ss/data-cs attributes")
    if f'const A="{BASE88_ALPHABET.replace(chr(92), chr(92) * 2)}"' not in loader:
        raise ValueError("viser's loader uses another base-88 alphabet")
    css_bytes, js_bytes = int(data["ss"]), int(data["cs"])
    size = css_bytes + js_bytes
    if not (js_bytes > 0 and size <= MAX_UNPACKED_BYTES):
        raise ValueError(f"implausible unpacked sizes {css_bytes} + {js_bytes} bytes")
    unpacked = zstandard.ZstdDecompressor().decompress(
        base88_decode(data["p"]), max_output_size=size
    )
    if len(unpacked) != size:
        raise ValueError(f"unpacked {len(unpacked)} bytes, the page says {size}")
    app_text = unpacked[css_bytes:].decode("utf-8", errors="replace").removeprefix(_BOM)
    return _sha256_source(loader), _sha256_source(app_text)


@lru_cache(maxsize=4)
def viser_script_hashes_of(path: Path) -> tuple[str, str]:
    """``viser_script_hashes`` of the file at ``path`` (computed once per process, ~0.1 s)."""
    return viser_script_hashes(path.read_text(encoding="utf-8"))
