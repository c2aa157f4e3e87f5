"""The embedded Dask cluster of a study is not open to other local processes.

A Dask scheduler runs whatever function a client sends it, so a scheduler on a loopback
``tcp://`` port would let any local user run code as the console. The embedded cluster speaks
mutual TLS with a certificate made for it (``Security.temporary``). Checked at the socket, so
that the refusal is the scheduler's, not a client library's: a TLS client without a
certificate, one with a certificate of another (throwaway) authority, and plain TCP all get no
Dask conversation; the study's own client works.
"""

from __future__ import annotations

import contextlib
import socket
import ssl
from pathlib import Path

import pytest
from distributed.security import Security

from hils.studies.cluster import dask_client


def _inc(x: int) -> int:
    return x + 1


def _tls_refused(host: str, port: int, cert: tuple[Path, Path] | None) -> None:
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    ctx.check_hostname = False
    ctx.verify_mode = ssl.CERT_NONE  # this client trusts anything: only the server may refuse
    if cert is not None:
        ctx.load_cert_chain(str(cert[0]), str(cert[1]))
    with (
        socket.create_connection((host, port), timeout=10) as raw,
        pytest.raises((ssl.SSLError, ConnectionError)),  # TLS 1.3: the alert on first read
        ctx.wrap_socket(raw) as s,
    ):
        s.sendall(b"\x00" * 16)
        if not s.recv(1):
            raise ConnectionError("closed")


def test_only_the_study_reaches_the_embedded_cluster(tmp_path):
    other = Security.temporary()  # another authority's certificate, as another process might
    (tmp_path / "cert.pem").write_text(str(other.tls_client_cert))
    (tmp_path / "key.pem").write_text(str(other.tls_client_key))
    with dask_client(workers=1) as client:
        address = client.scheduler.address
        assert address.startswith("tls://127.0.0.1:")
        host, port = address.removeprefix("tls://").rsplit(":", 1)
        assert client.submit(_inc, 1).result(timeout=60) == 2  # the study's own client works
        _tls_refused(host, int(port), None)
        _tls_refused(host, int(port), (tmp_path / "cert.pem", tmp_path / "key.pem"))
        with socket.create_connection((host, int(port)), timeout=10) as raw:  # plain TCP
            raw.sendall(b"\x00" * 64)
            with contextlib.suppress(ConnectionResetError):  # reset or closed: no Dask reply
                assert raw.recv(64) == b""
