"""The Dask cluster of the studies (``esostc robust``, ``esostc tune``): a local cluster of
single-threaded worker processes that ignore SIGINT, or a running scheduler (``tcp://HOST:PORT``,
probed for a Dask handshake first); ``completed`` yields finished tasks while it watches for lost
workers (the limits: ``CONNECT_TIMEOUT``, ``LOST_WAIT``; robust.py's docstring tells the whole story)."""
from __future__ import annotations

import logging
import os
import signal
import socket
import struct
import threading
import time
from collections.abc import Iterator
from concurrent.futures import CancelledError
from contextlib import AbstractContextManager, contextmanager

import dask
from distributed import Client, LocalCluster, wait
from distributed.scheduler import KilledWorker

from codegen.errors import ClusterError, UsageError, shown

from .mainguard import main_not_reimported

WORKERS_MAX = 1024


CONNECT_TIMEOUT = 10.0       # s for a --scheduler to accept and send its handshake


HANDSHAKE_MAX = 1 << 20      # bytes: a Dask handshake is a few hundred; more is another service


WORKERS_WAIT = 30.0          # s for a first worker to register with a --scheduler


LOST_WAIT = 30.0             # s a study waits without any worker before it stops (keeping what finished)


POLL = 0.5                   # s between checks of the workers while no task completes


def check_cluster_args(workers, scheduler) -> None:
    """--workers (a local cluster's size) or --scheduler (a running cluster), not both (UsageError)."""
    if workers is not None and scheduler is not None:
        raise UsageError("--scheduler: give either --workers or --scheduler, not both")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or not 1 <= workers <= WORKERS_MAX):
        raise UsageError(f"--workers: must be an integer in 1..{WORKERS_MAX}, got {workers!r}")
    if scheduler is not None:
        scheduler_host_port(scheduler)


def scheduler_host_port(scheduler) -> tuple[str, int]:
    """(host, port) of a ``tcp://HOST:PORT`` address (UsageError otherwise)."""
    bad = UsageError(f"--scheduler: expected an address like tcp://HOST:PORT, got {shown(scheduler)}")
    if not isinstance(scheduler, str) or not scheduler.startswith("tcp://"):
        raise bad
    host, sep, port = scheduler[len("tcp://"):].rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not sep or not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise bad
    return host, int(port)


def _recv_exactly(sock: socket.socket, n: int, deadline: float) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError
        sock.settimeout(left)
        got = sock.recv(min(65536, n - len(buf)))
        if not got:
            raise ConnectionResetError("closed the connection")
        buf += got
    return bytes(buf)


def probe_scheduler(scheduler: str, timeout: float | None = None) -> None:
    """Refuse (UsageError, within ``timeout`` s) an address that does not answer as a Dask scheduler:
    it must accept a TCP connection and send the handshake a Dask server sends first on every
    connection, one message framed as distributed's TCP comm frames it (an 8-byte length, then a
    frame count and lengths).  ``distributed.Client`` waits for that handshake without a timeout,
    and reads another service's first 8 bytes as a length to allocate."""
    timeout = CONNECT_TIMEOUT if timeout is None else timeout
    host, port = scheduler_host_port(scheduler)
    deadline = time.monotonic() + timeout
    where = f"--scheduler: {scheduler}"
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except socket.gaierror as exc:
        raise UsageError(f"{where}: unknown host {host!r} ({exc.strerror})") from None
    except TimeoutError:
        raise UsageError(f"{where}: no connection within {timeout:g} s") from None
    except OSError as exc:
        raise UsageError(f"{where}: cannot connect ({exc.strerror or exc}); is a Dask scheduler running "
                         "there?") from None
    try:
        with sock:
            (size,) = struct.unpack("<Q", _recv_exactly(sock, 8, deadline))
            if not 16 <= size <= HANDSHAKE_MAX:
                raise ValueError
            body = _recv_exactly(sock, size, deadline)
            (frames,) = struct.unpack_from("<Q", body)
            if not 1 <= frames <= 64 or 8 * (frames + 1) > size:
                raise ValueError
            lengths = struct.unpack_from(f"<{frames}Q", body, 8)
            if 8 * (frames + 1) + sum(lengths) != size:
                raise ValueError
            # its own handshake back (the same options): the scheduler completes the handshake and
            # sees a plain close, instead of logging one that never completed
            sock.sendall(struct.pack("<Q", size) + body)
    except TimeoutError:
        raise UsageError(f"{where}: connected, but no Dask handshake within {timeout:g} s (not a Dask "
                         "scheduler, or it hangs)") from None
    except ValueError:
        raise UsageError(f"{where}: answers, but not as a Dask scheduler (another service on that "
                         "port?)") from None
    except OSError as exc:
        raise UsageError(f"{where}: the connection failed during the handshake ({exc.strerror or exc})") from None


def check_client(client, workers, scheduler) -> None:
    """A given Dask client excludes --workers and --scheduler (its workers are used as they are)."""
    if client is not None and (workers is not None or scheduler is not None):
        raise UsageError("--workers/--scheduler: not with a Dask client given (its workers run the study)")


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


@contextmanager
def _signal_handled(signum: int, handler) -> Iterator[None]:
    """``handler`` for ``signum`` inside, the old one restored after; a no-op outside the main
    thread (only it may set a handler)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signum, handler)
    try:
        yield
    finally:
        signal.signal(signum, old)


def _children_ignore_sigint() -> AbstractContextManager[None]:
    """Processes started inside ignore SIGINT (inherited across exec): Ctrl-C, which a terminal
    sends to the whole process group, then reaches only this process, which closes the cluster,
    instead of every worker dying with a traceback.  (A Ctrl-C during the start is lost.)"""
    return _signal_handled(signal.SIGINT, signal.SIG_IGN)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def terminate_as_interrupt() -> AbstractContextManager[None]:
    """SIGTERM (``kill``, a batch system's stop) raises KeyboardInterrupt, as Ctrl-C does, so a study
    or a tune stops the same way and keeps what finished (only in the main thread)."""
    return _signal_handled(signal.SIGTERM, _raise_interrupt)


@contextmanager
def _quiet_client_logs() -> Iterator[None]:
    """distributed's client logs a lost scheduler as tracebacks on stderr, while it retries; the
    study reports it in one line (ClusterError), so only its critical messages pass meanwhile."""
    logs = [logging.getLogger(name) for name in ("distributed", *logging.root.manager.loggerDict)
            if name == "distributed" or name.startswith("distributed.")]
    old = [log.level for log in logs]
    for log in logs:
        log.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for log, level in zip(logs, old):
            log.setLevel(level)


@contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None,
                probe: bool = True) -> Iterator[tuple[object, int]]:
    """(client, worker count): a local cluster of single-threaded processes, or a running scheduler
    (``probe_scheduler`` first unless ``probe`` is false: the caller did)."""
    if scheduler is not None:
        if probe:
            probe_scheduler(scheduler)
        with _quiet_client_logs():
            try:
                client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT:g}s")
            except Exception as exc:  # noqa: BLE001 -- whatever the connection raises is one line
                raise UsageError(f"--scheduler: cannot connect to {scheduler}: {type(exc).__name__}: "
                                 f"{exc}") from None
            try:
                try:
                    client.wait_for_workers(1, timeout=WORKERS_WAIT)
                except TimeoutError:
                    raise UsageError(f"--scheduler: no worker registered with {scheduler} within "
                                     f"{WORKERS_WAIT:g} s") from None
                yield client, len(client.nthreads())
            finally:
                client.close()
        return
    n = default_workers() if workers is None else workers
    # no dashboard, so no statistical profiler either (it samples every worker thread every 10 ms)
    with dask.config.set({"distributed.worker.profile.enabled": False}), _children_ignore_sigint(), \
            main_not_reimported():   # a plain script (no __main__ guard) is not run again by its workers
        # the scheduler's HTTP endpoint (health checks) on a free loopback port, never a fixed 8787
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address="127.0.0.1:0", silence_logs=logging.CRITICAL)
    try:
        client = Client(cluster)
        try:
            yield client, n
        finally:
            client.close()
    finally:
        cluster.close()


@contextmanager
def use_client(client=None, workers: int | None = None, scheduler: str | None = None,
               probe: bool = True) -> Iterator[tuple[object, int]]:
    """(client, worker count): ``client`` itself when given (left open: several studies share one
    cluster, as ``esostc tune`` does), else a new one from ``dask_client(workers, scheduler)``."""
    if client is not None:
        check_client(client, workers, scheduler)
        yield client, max(1, len(client.nthreads()))
        return
    with dask_client(workers, scheduler, probe) as pair:
        yield pair


def _live_workers(client) -> int:
    if getattr(client, "status", "running") != "running":   # lost its scheduler: reconnecting or closed
        return 0
    try:
        return len(client.nthreads())
    except Exception:  # noqa: BLE001 -- a scheduler that went away counts as no worker
        return 0


def completed(client, futures, where: str = "the cluster", lost_wait: float | None = None) -> Iterator:
    """``futures`` as they complete (their results), in any order (a set is used as is: what the caller
    adds to it while iterating is waited for too); ClusterError when the cluster has
    had no worker for ``lost_wait`` s (default ``LOST_WAIT``: a lost worker's tasks go to the others,
    Dask's own retry) or a task killed the workers it ran on (``KilledWorker``)."""
    lost_wait = LOST_WAIT if lost_wait is None else lost_wait
    opt = "--scheduler: " if where.startswith("tcp://") else ""
    pending = futures if isinstance(futures, set) else set(futures)
    alone_since: float | None = None
    while pending:
        try:
            done, _ = wait(list(pending), timeout=POLL, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        except CancelledError:   # the client lost its scheduler (distributed raises subclasses of it)
            raise ClusterError(f"{opt}the connection to {where} was lost (its scheduler stopped?); the study's "
                               "tasks were cancelled") from None
        got = False
        for fut in done:
            try:
                value = fut.result(timeout=POLL)
            except TimeoutError:     # its result was on a worker that died: recomputed, if a worker is left
                continue
            except KilledWorker as exc:
                raise ClusterError(f"{opt}a task of the study was running on each of the workers of "
                                   f"{where} that died ({exc})") from None
            except CancelledError:
                raise ClusterError(f"{opt}the connection to {where} was lost (its scheduler stopped?); the "
                                   "study's tasks were cancelled") from None
            pending.discard(fut)
            got = True
            yield fut, value
        if got or _live_workers(client) > 0:
            alone_since = None
        elif alone_since is None:
            alone_since = time.monotonic()
        elif time.monotonic() - alone_since >= lost_wait:
            if getattr(client, "status", "running") != "running":
                raise ClusterError(f"{opt}the connection to {where} was lost and not restored within {lost_wait:g} s")
            raise ClusterError(f"{opt}every worker of {where} was lost and none came back within {lost_wait:g} s")
