"""The embedded Dask cluster of a study is not open to other local processes.

A Dask scheduler runs whatever function a client sends it, so a scheduler on a loopback
``tcp://`` port would let any local user run code as the console. The embedded cluster speaks
mutual TLS with a certificate made for it (``Security.temporary``): a client without it is
refused, over TLS and over plain TCP.
"""

from __future__ import annotations

import pytest
from distributed import Client

from hils.studies.cluster import dask_client


def _inc(x: int) -> int:
    return x + 1


def test_only_the_study_reaches_the_embedded_cluster():
    with dask_client(workers=1) as client:
        address = client.scheduler.address
        assert address.startswith("tls://127.0.0.1:")
        assert client.submit(_inc, 1).result(timeout=60) == 2  # the study's own client works
        with pytest.raises((TypeError, OSError)):  # no certificate: refused
            Client(address, timeout=5, set_as_default=False)
        with pytest.raises(OSError):  # plain TCP to the TLS listener: refused
            Client(address.replace("tls://", "tcp://"), timeout=5, set_as_default=False)
