"""Where the chunks of a study run: in this process, in local processes, or on Dask.

Every backend calls the same pure function on the same task objects, so the
results do not depend on the backend: a chunk is a function of its
configuration and seeds only. Results are yielded as they complete (in any
order) together with the task's index, so the caller can store each one as
soon as it exists.

* ``"serial"``: a plain loop in this process.
* ``"joblib"``: ``workers`` local processes (the loky backend).
* ``"dask"``: a ``distributed`` cluster, an existing one (``scheduler`` = its
  address or a ``distributed.Client``) or a ``LocalCluster`` of ``workers``
  single-threaded worker processes started for the run and closed after it.
  Tasks lost with a dying worker are rerun by the scheduler on another one.

joblib, dask and distributed come with the ``[distributed]`` extra.

A joblib worker watches its parent process: if the parent dies (``SIGKILL``, a
crashed session), the worker exits within a second instead of living on. A Dask
scheduler address is checked before anything is sent: a malformed address or one
nothing listens on is a :class:`~toolbox.errors.ConfigurationError` within seconds.
"""

from __future__ import annotations

import functools
import logging
import os
import pickle
import socket
import threading
import time
import uuid
from collections.abc import Callable, Generator, Sequence
from typing import Any

from ..errors import ConfigurationError, ParameterError
from ..plugins import imported_plugins, load_plugins
from ..validation import check_choice, check_int

__all__ = ["BACKENDS", "run_tasks"]

log = logging.getLogger(__name__)

BACKENDS = ("serial", "joblib", "dask")


def run_tasks(fn: Callable[[Any], Any], tasks: Sequence[Any], *, backend: str = "serial", workers: int | None = None,
              scheduler=None) -> Generator[tuple[int, Any], None, None]:
    """Apply ``fn`` to every task; yield ``(index, result)`` pairs as they complete.

    Parameters
    ----------
    fn : callable
        A module-level (importable) function, so other processes can run it.
    tasks : sequence
        Picklable arguments, one per call.
    backend : {"serial", "joblib", "dask"}
    workers : int, optional
        Processes for ``joblib`` and for a new Dask ``LocalCluster`` (default 2).
    scheduler : str or distributed.Client, optional
        Dask only: the address of a running scheduler (``tcp://host:8786``) or a
        connected client; without it a ``LocalCluster`` is started.

    Returns
    -------
    generator of (int, object)
        The task's index in ``tasks`` and ``fn(task)``. Close it (or exhaust it) to
        stop the workers and a cluster it started.
    """
    check_choice("backend", backend, BACKENDS)
    workers = 2 if workers is None else check_int("workers", workers, low=1)
    if scheduler is not None and backend != "dask":
        raise ParameterError("scheduler", scheduler, "only with backend='dask'")
    if not (scheduler is None or isinstance(scheduler, str) or hasattr(scheduler, "map")):
        raise ParameterError("scheduler", scheduler, "a scheduler address (str) or a distributed.Client")
    if backend == "serial" or not tasks:
        return _serial(fn, tasks)
    plugins = imported_plugins()
    if plugins:  # the tasks hold a user's parts: the workers import the same modules first
        dumps = _cloudpickle().dumps  # as the backends pickle (python-control systems hold lambdas)
        fn, tasks = functools.partial(_with_plugins, fn, plugins), [dumps(t) for t in tasks]
    if backend == "joblib":
        return _joblib(fn, tasks, workers)
    return _dask(fn, tasks, workers, scheduler)


def _cloudpickle():
    try:
        import cloudpickle
    except ImportError:  # pragma: no cover - joblib vendors it
        from joblib.externals import cloudpickle
    return cloudpickle


def _with_plugins(fn, plugins, payload):
    """In a worker: import the modules given to ``--import``, then unpickle and run the task.

    A task that holds a class of a module imported from a file (``--import parts.py``)
    cannot be unpickled in a process that has not imported it; so the task travels
    pickled and is unpickled only after the worker has imported the same modules.
    """
    load_plugins(plugins)
    return fn(pickle.loads(payload))


def _serial(fn, tasks):
    for i, task in enumerate(tasks):
        yield i, fn(task)


#: Seconds to wait for a Dask scheduler to answer once its port accepts connections.
CONNECT_TIMEOUT = 10.0
_watching = False


def _indexed(fn, i, task):
    _watch_parent()
    return i, fn(task)


def _watch_parent(period: float = 0.5) -> None:
    """In a worker process: exit as soon as the process that started it is gone.

    A worker whose parent was killed would otherwise go on computing (and holding
    memory and a core) until the pool's idle timeout; when the parent dies the worker
    is re-parented, so a change of ``os.getppid()`` tells.
    """
    global _watching
    if _watching:
        return
    _watching = True
    parent = os.getppid()

    def watch():
        while True:
            time.sleep(period)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="toolbox-parent-watch", daemon=True).start()


def check_scheduler(address: str, timeout: float = 5.0) -> str:
    """``address`` if it is a well-formed Dask scheduler address whose port accepts a
    connection (TCP and TLS; other transports are left to Dask).

    Raises
    ------
    ConfigurationError
        Malformed, or nothing listens there (refused, unreachable, timed out).
    """
    try:
        from distributed.comm import parse_address, parse_host_port
    except ImportError:  # pragma: no cover - depends on the installation
        raise ConfigurationError("backend 'dask' needs distributed: pip install 'mfapc-toolbox[distributed]'") from None
    try:
        scheme, location = parse_address(address)
        host, port = parse_host_port(location) if scheme in ("tcp", "tls") else (None, None)
    except (ValueError, TypeError) as exc:
        raise ConfigurationError(
            f"scheduler {address!r}: not a scheduler address like tcp://host:8786 ({exc})") from None
    if host is not None:
        try:
            socket.create_connection((host, int(port)), timeout=timeout).close()
        except OSError as exc:
            raise ConfigurationError(f"scheduler {address}: cannot connect ({exc.strerror or exc})") from None
    return address


def _joblib(fn, tasks, workers):
    try:
        from joblib import Parallel, delayed
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ConfigurationError("backend 'joblib' needs joblib: pip install 'mfapc-toolbox[distributed]'") from exc
    parallel = Parallel(n_jobs=workers, backend="loky", return_as="generator_unordered")
    yield from parallel(delayed(_indexed)(fn, i, task) for i, task in enumerate(tasks))


def _dask(fn, tasks, workers, scheduler):
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ConfigurationError("backend 'dask' needs distributed: pip install 'mfapc-toolbox[distributed]'") from exc
    cluster = None
    own_client = not isinstance(scheduler, Client)
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
        log.info("dask: started a LocalCluster with %d workers at %s", workers, cluster.scheduler_address)
    elif isinstance(scheduler, str):
        try:
            client = Client(check_scheduler(scheduler), timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            raise ConfigurationError(f"scheduler {scheduler}: no Dask scheduler answered ({exc})") from None
    else:
        client = scheduler
    try:
        # Unique keys: a long-lived scheduler must not hand back another run's results.
        run = uuid.uuid4().hex[:12]
        futures = client.map(fn, tasks, key=[f"toolbox-chunk-{run}-{i}" for i in range(len(tasks))], pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for future in as_completed(futures):
            result = future.result()
            # Let the scheduler forget it: a worker lost later must not cost a recompute.
            future.release()
            yield index[future.key], result
    finally:
        if own_client:
            client.close()
        if cluster is not None:
            cluster.close()
