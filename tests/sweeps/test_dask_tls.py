"""A tls:// scheduler without the client's TLS settings is refused with one line naming --scheduler and
the settings to give, before any connection (dask's own error was a TypeError: an internal error)."""

from __future__ import annotations

import pytest

from qsslap_vehicle.errors import ArgumentError


def test_a_tls_scheduler_without_the_clients_certificate_is_refused(monkeypatch):
    pytest.importorskip("dask.distributed")
    import dask

    from qsslap.sweeps import DaskRunner

    with dask.config.set({"distributed.comm.tls.ca-file": None, "distributed.comm.tls.client.cert": None}):
        with pytest.raises(ArgumentError) as exc:
            DaskRunner(scheduler="tls://127.0.0.1:9")
    assert exc.value.argument == "scheduler"
    assert "DASK_DISTRIBUTED__COMM__TLS__CA_FILE" in str(exc.value) and "\\n" not in str(exc.value)
