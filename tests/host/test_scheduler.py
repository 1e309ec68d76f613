"""A broken ``--scheduler`` (issue 20 item 3): refused in one line within a bounded time, never a hang.

Every service is started here on 127.0.0.1 and stopped afterwards: a port that answers like an HTTP
server (garbage to Dask), a port that accepts and never answers, and a real Dask scheduler whose
only worker (a ``dask worker --no-nanny`` process) is killed while the study runs.
"""
from __future__ import annotations

import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest
from distributed import LocalCluster
from distributed.diagnostics.plugin import SchedulerPlugin

from codegen.errors import UsageError
from host_sim.studies import cluster as dask_cluster
from host_sim.studies.cluster import probe_scheduler, scheduler_host_port

from helpers import ROOT, paper_text_without_envelope, run_cli, write_config

pytestmark = [pytest.mark.cc, pytest.mark.dask, pytest.mark.slow]


class _Server:
    """A TCP server on a free loopback port: ``reply`` is sent to each connection (None: nothing,
    the connection is held open until the server stops)."""

    def __init__(self, reply: bytes | None):
        self.reply, self.held = reply, []
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.sock.settimeout(0.1)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.stopping = threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        while not self.stopping.is_set():
            try:
                conn, _ = self.sock.accept()
            except TimeoutError:
                continue
            if self.reply is None:
                self.held.append(conn)
            else:
                conn.sendall(self.reply)
                conn.close()

    def stop(self) -> None:
        self.stopping.set()
        self.thread.join(5)
        for conn in self.held:
            conn.close()
        self.sock.close()


@pytest.fixture
def http_port():
    server = _Server(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\nConnection: close\r\n\r\n")
    yield server.address
    server.stop()


@pytest.fixture
def silent_port(monkeypatch):
    monkeypatch.setattr(dask_cluster, "CONNECT_TIMEOUT", 1.0)
    server = _Server(None)
    yield server.address
    server.stop()


def _closed_port() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp://127.0.0.1:{s.getsockname()[1]}"    # closed again: nothing listens there


def _config(tmp_path, extra: str = ""):
    return write_config(tmp_path, paper_text_without_envelope().replace("samples = 256 ", "samples = 4 ") + extra)


def _one_line(rc: int, out: str, err: str, fragment: str, status: int = 2) -> None:
    assert "Traceback" not in out + err
    assert rc == status, (rc, out, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("esostc: error: --scheduler: "), err
    assert fragment in lines[0], lines[0]


@pytest.mark.parametrize("command", ["robust", "tune"])
def test_a_port_of_another_service_is_refused_in_one_line(command, http_port, tmp_path, capsys):
    """Once a 53-line traceback ending 'Unable to allocate 3.07 EiB' (HTTP's first 8 bytes read as a length)."""
    argv = [command, "--config", str(_config(tmp_path)), "--scheduler", http_port]
    if command == "tune":
        argv += ["--out", str(tmp_path / "t.toml"), "--budget", "2"]
    t0 = time.monotonic()
    rc, out, err = run_cli(capsys, *argv)
    _one_line(rc, out, err, "answers, but not as a Dask scheduler")
    assert time.monotonic() - t0 < 10
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cfg.toml"]


@pytest.mark.parametrize("command", ["robust", "tune"])
def test_a_port_that_never_answers_times_out(command, silent_port, tmp_path, capsys):
    """Once no output after 590 s: the handshake has the connection's timeout (1 s here)."""
    argv = [command, "--config", str(_config(tmp_path)), "--scheduler", silent_port]
    if command == "tune":
        argv += ["--out", str(tmp_path / "t.toml"), "--budget", "2"]
    t0 = time.monotonic()
    rc, out, err = run_cli(capsys, *argv)
    _one_line(rc, out, err, "connected, but no Dask handshake within 1 s")
    assert time.monotonic() - t0 < 10


def test_a_closed_port_is_refused(tmp_path, capsys):
    rc, out, err = run_cli(capsys, "robust", "--config", str(_config(tmp_path)), "--scheduler", _closed_port())
    _one_line(rc, out, err, "cannot connect")


@pytest.mark.parametrize("address", ["tcp://127.0.0.1", "tcp://127.0.0.1:0", "tcp://127.0.0.1:70000",
                                     "tcp://:8786", "udp://127.0.0.1:8786", "127.0.0.1:8786", "tcp://h:8x"])
def test_malformed_addresses(address):
    with pytest.raises(UsageError, match="^--scheduler: expected an address like tcp://HOST:PORT"):
        scheduler_host_port(address)


def test_the_probe_accepts_a_real_scheduler_and_parses_ipv6():
    assert scheduler_host_port("tcp://[::1]:8786") == ("::1", 8786)
    with LocalCluster(n_workers=0, processes=False, protocol="tcp", host="127.0.0.1", dashboard_address="127.0.0.1:0",
                      silence_logs=logging.CRITICAL) as cluster:
        probe_scheduler(cluster.scheduler_address, timeout=5.0)      # no error: a Dask handshake


class _KillOnResults(SchedulerPlugin):
    """Kills the next worker process each time the client has taken a result (and released it): the
    first after the first result; the second after a result the study got once the first had died."""

    def __init__(self, workers: list[subprocess.Popen]):
        self.workers, self.killed = list(workers), []

    def transition(self, key, start, finish, *args, **kwargs):
        released = str(kwargs.get("stimulus_id", "")).startswith("client-releases-keys")   # not a lost result
        if start == "memory" and finish in ("released", "forgotten") and released and self.workers:
            worker = self.workers.pop(0)
            os.kill(worker.pid, signal.SIGKILL)
            self.killed.append(worker)


def test_lost_workers_rerun_on_the_others_then_the_study_stops_keeping_what_finished(tmp_path, capsys, monkeypatch,
                                                                                     cache_env):
    """Two workers, killed one after the other: the study goes on with the second (Dask reruns the lost
    tasks there), and once none is left it stops after LOST_WAIT (1 s here) with one line, exit 1, the
    runs that finished written, marked partial (once stuck at '0/16 runs' for ever)."""
    monkeypatch.setattr(dask_cluster, "LOST_WAIT", 1.0)
    cfg = _config(tmp_path).read_text().replace("samples = 4 ", "samples = 512 ")
    cfg_file = write_config(tmp_path, cfg)
    env = dict(os.environ, ESOSTC_CACHE=str(cache_env),
               PYTHONPATH=os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
    with LocalCluster(n_workers=0, processes=False, protocol="tcp", host="127.0.0.1", dashboard_address="127.0.0.1:0",
                      silence_logs=logging.CRITICAL) as cluster:
        workers = [subprocess.Popen([sys.executable, "-m", "dask", "worker", cluster.scheduler_address, "--nthreads",
                                     "1", "--no-nanny", "--no-dashboard", "--host", "127.0.0.1"],
                                    cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                   for _ in range(2)]
        try:
            deadline = time.monotonic() + 60
            while len(cluster.scheduler.workers) < 2:
                assert time.monotonic() < deadline, "the workers did not register"
                time.sleep(0.1)
            plugin = _KillOnResults(workers)
            cluster.scheduler.add_plugin(plugin)
            t0 = time.monotonic()
            rc, out, err = run_cli(capsys, "robust", "--config", str(cfg_file), "--scheduler",
                                   cluster.scheduler_address, "--out", str(tmp_path / "study"), "--quiet")
            elapsed = time.monotonic() - t0
        finally:
            for worker in workers:
                worker.kill()
                worker.wait(10)
    assert plugin.killed == workers, "the study did not go on after its first worker was lost"
    _one_line(rc, out, err, f"every worker of {cluster.scheduler_address} was lost and none came back within 1 s",
              status=1)
    assert elapsed < 60
    rows = (tmp_path / "study" / "runs.csv").read_text().splitlines()[1:]
    assert 128 <= len(rows) < 512 and len(rows) % 64 == 0, len(rows)      # whole tasks of 64 runs, two or more
    assert "PARTIAL (--scheduler: every worker" in (tmp_path / "study" / "summary.md").read_text()
    assert f"{len(rows)} of 512 runs finished" in out and "wrote " in out
