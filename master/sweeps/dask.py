"""Sweeps on a Dask cluster (``dask.distributed``).

``workers=N`` starts a :class:`~dask.distributed.LocalCluster` of N worker processes on this
machine; ``scheduler="tcp://HOST:PORT"`` uses a running scheduler (workers started on other
machines with ``dask worker tcp://HOST:PORT``, see ``docs/sweeps.md``).

The client sends the sweep's definition once per worker process (the vehicle's values, the
target, the parameter keys) and then chunks of setups; each worker process keeps one state per
sweep (the vehicle, the shared up-shift speeds, and on the FMU backend the FMU it loads in
that process) and returns rows.  The client writes the rows as they come, so the output and
its resumption are the same as a local run's; only the order of the chunks in a CSV differs
(:func:`qsslap.sweeps.read_table` returns setup order).
"""

from __future__ import annotations

import uuid
from collections import deque

from qsslap_vehicle.errors import ArgumentError

from .evaluate import _batch, evaluate_chunk

#: per worker process: sweep token -> (vehicle, target, keys, builder)
_STATE: dict = {}


def _pack_vehicle(v):
    return (v.name, dict(v.values), v.source, dict(v.stored))


def _unpack_vehicle(packed):
    from qsslap_vehicle.vehicle import Vehicle

    name, values, source, stored = packed
    return Vehicle.from_values(name, values, source, stored)


def _state(token, spec):
    st = _STATE.get(token)
    if st is None:
        packed, target, keys = spec
        vehicle = _unpack_vehicle(packed)
        builder = _batch().ParamsBuilder(vehicle) if target.batched else None
        st = _STATE[token] = (vehicle, target, keys, builder)
        while len(_STATE) > 4:  # old sweeps of a long-lived worker
            _STATE.pop(next(iter(_STATE)))
    return st


def work_chunk(token, spec, indices, rows, threads=1):
    """Run on a worker: the rows of one chunk of setups (as :func:`qsslap.sweeps.evaluate.evaluate_chunk`)."""
    vehicle, target, keys, builder = _state(token, spec)
    return evaluate_chunk(vehicle, target, keys, indices, rows, threads=threads, builder=builder)


_TLS_HINT = ("set DASK_DISTRIBUTED__COMM__TLS__CA_FILE, DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT and "
             "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY (PEM files; or distributed.comm.tls in dask's config), "
             "see docs/sweeps.md")


def _check_tls_settings():
    """A ``tls://`` scheduler needs the client's TLS files in dask's configuration (the environment's
    ``DASK_DISTRIBUTED__COMM__TLS__*`` or dask's config file): else one clear refusal, before connecting."""
    import dask

    tls = dask.config.get("distributed.comm.tls", default={}) or {}
    client = tls.get("client") or {}
    if not tls.get("ca-file") or not client.get("cert"):
        raise ArgumentError("scheduler", f"a tls:// scheduler needs the client's certificate: {_TLS_HINT}")


class DaskRunner:
    """Runs a sweep's chunks on a Dask cluster: a new local one (``workers``) or a running one (``scheduler``).

    Give it to :func:`qsslap.sweeps.run_sweep` as ``runner``; close it (or use it as a context manager) when
    done. Each worker process keeps one state per sweep (the vehicle, the shared up-shift speeds,
    the FMU it loaded), so only chunks of setups travel after the first.

    Parameters
    ----------
    workers : int, optional
        Start a local cluster of this many worker processes (one thread each) on this machine.
    scheduler : str, optional
        The address (``tcp://HOST:PORT``) of a running scheduler; its workers run pickled work
        (use your own scheduler). Given, ``workers`` is not used.
    threads_per_worker : int, default 1
        Numba threads each chunk uses on its worker.
    window : int, optional
        Chunks in flight at once (default 4 per worker).

    Raises
    ------
    qsslap.ArgumentError
        dask.distributed is not installed (the ``dask`` extra), the scheduler cannot be reached
        (``scheduler``), or ``workers`` < 1.
    """

    def __init__(self, workers=None, scheduler=None, threads_per_worker=1, window=None):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise ArgumentError("scheduler" if scheduler else "workers",
                                "needs dask.distributed (pip install 'qsslap[dask]')") from None
        self.cluster = None
        self.threads = int(threads_per_worker)
        if scheduler:
            if str(scheduler).startswith("tls://"):
                _check_tls_settings()
            try:
                self.client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise ArgumentError("scheduler", f"cannot reach {scheduler} ({exc})") from None
            except (TypeError, ValueError) as exc:  # dask's word for TLS settings it cannot use
                raise ArgumentError("scheduler", f"cannot connect to {scheduler} with dask's TLS settings "
                                                 f"({' '.join(str(exc).split())[:160]}); {_TLS_HINT}") from None
        else:
            if workers is None or workers < 1:
                raise ArgumentError("workers", f"must be >= 1, got {workers}")
            self.cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=40)
            self.client = Client(self.cluster)
        self.window = window

    @property
    def n_workers(self):
        """The cluster's workers now (at least 1)."""
        return max(1, len(self.client.scheduler_info().get("workers", {})))

    def map_chunks(self, vehicle, target, keys, table, chunk_list):
        """The rows of every chunk, as the workers finish them (at most ``window`` chunks in flight).

        Parameters
        ----------
        vehicle : qsslap.Vehicle
            The baseline car (its values are sent once to each worker).
        target : Target
            What each setup runs on.
        keys : list of str
            The table's columns (canonical keys).
        table : numpy.ndarray
            The setups (setups x keys).
        chunk_list : list of numpy.ndarray
            The chunks: arrays of setup indices into ``table``.

        Yields
        ------
        list of dict
            The rows of one chunk (in the order the chunks finish). Closing the generator cancels the
            chunks still running.
        """
        from dask.distributed import as_completed

        token = uuid.uuid4().hex
        spec = (_pack_vehicle(vehicle), target, list(keys))
        [spec_f] = self.client.scatter([spec], broadcast=True, hash=False)  # a key of its own per sweep run
        todo = deque(chunk_list)
        window = self.window or 4 * self.n_workers
        ac = as_completed()
        inflight = set()

        def submit():
            idx = todo.popleft()
            fut = self.client.submit(work_chunk, token, spec_f, idx, table[idx], self.threads, pure=False)
            inflight.add(fut)
            ac.add(fut)

        try:
            for _ in range(min(window, len(todo))):
                submit()
            for fut in ac:
                rows = fut.result()
                inflight.discard(fut)
                fut.release()
                if todo:
                    submit()
                yield rows
        finally:  # interrupted (or done): nothing left running for this sweep
            if inflight:
                self.client.cancel(list(inflight))

    def close(self):
        """Close the client, and the local cluster where this runner started one."""
        try:
            self.client.close(timeout=20)
        finally:
            if self.cluster is not None:
                self.cluster.close(timeout=20)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
