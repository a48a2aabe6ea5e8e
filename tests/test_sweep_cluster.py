"""Sweeps on every scheduler give the same table; a lost worker loses no run; Ctrl-C stops.

The cluster tests start real Dask processes on 127.0.0.1 (a LocalCluster of 2 worker
processes; a ``dask scheduler`` and ``dask worker`` started here as separate processes) and
stop them. They are skipped, with the reason, only when dask.distributed is not importable.
"""

from __future__ import annotations

import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from frictobs.model.paper import NOMINAL_K, NOMINAL_L, NOMINAL_N
from frictobs.model.problem import Gains
from frictobs.simulation import Sampling
from frictobs.sweep import SweepSpec, SweepTask, chunk_spans, sweep
from frictobs.sweep.schedulers import execute
from frictobs.sweep.table import table_csv

from .cli_runner import command, last_line, signal_when_running

try:
    import distributed  # noqa: F401

    HAVE_DASK = True
except ImportError:
    HAVE_DASK = False

needs_dask = pytest.mark.skipif(not HAVE_DASK, reason="dask.distributed is not importable")

GAINS = Gains(L=NOMINAL_L, k=NOMINAL_K, N=NOMINAL_N)
LAB = Sampling(rate=5000, quantize=20000)
SPEC = SweepSpec(monte_carlo=12, spread=0.2, seed=5)
OPTIONS = {"sampling": LAB, "T": 0.3}


@pytest.fixture(scope="module")
def reference(arm):
    """The sweep run inline in one chunk: the table every other scheduler must reproduce."""
    return table_csv(sweep(arm, SPEC, gains=GAINS, chunk=12, **OPTIONS).columns)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask_cli() -> str:
    path = Path(sys.executable).with_name("dask")
    return str(path) if path.exists() else shutil.which("dask") or "dask"


class _Cluster:
    """A ``dask scheduler`` and ``workers`` single-threaded ``dask worker`` processes."""

    def __init__(self, workers: int, *, nanny: bool = True) -> None:
        port = _free_port()
        self.address = f"tcp://127.0.0.1:{port}"
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        self.scheduler = subprocess.Popen(
            [_dask_cli(), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], **quiet
        )
        extra = [] if nanny else ["--no-nanny"]
        self.workers = [
            subprocess.Popen(
                [_dask_cli(), "worker", self.address, "--nthreads", "1", "--no-dashboard", *extra], **quiet
            )
            for _ in range(workers)
        ]
        from dask.distributed import Client

        deadline = time.monotonic() + 300
        while True:
            try:
                with Client(self.address, timeout="2s") as c:
                    if len(c.scheduler_info()["workers"]) == workers:
                        return
            except OSError:  # the scheduler is not listening yet
                time.sleep(0.3)
                continue
            if time.monotonic() > deadline:
                self.stop()
                raise RuntimeError("the Dask test cluster did not start within 300 s")
            time.sleep(0.3)

    def stop(self) -> None:
        for p in [*self.workers, self.scheduler]:
            if p.poll() is None:
                p.terminate()
        for p in [*self.workers, self.scheduler]:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()


def test_threads_give_the_inline_table(arm, reference):
    got = sweep(arm, SPEC, gains=GAINS, chunk=5, scheduler="threads", workers=2, **OPTIONS)
    assert table_csv(got.columns) == reference


@needs_dask
def test_a_local_cluster_of_two_worker_processes_gives_the_inline_table(arm, reference):
    got = sweep(arm, SPEC, gains=GAINS, chunk=4, scheduler="processes", workers=2, **OPTIONS)
    assert table_csv(got.columns) == reference


@needs_dask
def test_a_scheduler_and_worker_started_as_processes_give_the_inline_table(arm, reference):
    cluster = _Cluster(1)
    try:
        got = sweep(arm, SPEC, gains=GAINS, chunk=3, scheduler=cluster.address, **OPTIONS)
    finally:
        cluster.stop()
    assert table_csv(got.columns) == reference
    assert cluster.scheduler.poll() is not None and all(w.poll() is not None for w in cluster.workers)


@needs_dask
def test_a_worker_killed_mid_sweep_loses_no_run_and_duplicates_none(arm):
    spec = SweepSpec(monte_carlo=24, spread=0.2, seed=9)
    options = {"sampling": LAB, "T": 1.0}
    task = SweepTask(plant=arm, model=arm, compensator=arm.friction, gains=GAINS, spec=spec, options=options)
    spans = chunk_spans(spec.size, 2)
    cluster = _Cluster(2, nanny=False)
    received: list[tuple[int, int]] = []
    parts: dict[int, dict] = {}

    def on_chunk(a: int, b: int, cols: dict) -> None:
        received.append((a, b))
        parts[a] = cols
        if len(received) == 1:  # both workers are busy: kill one of the two worker processes
            cluster.workers[0].kill()

    try:
        execute(task, spans, scheduler=cluster.address, on_chunk=on_chunk)
    finally:
        cluster.stop()
    assert cluster.workers[0].returncode == -signal.SIGKILL
    assert sorted(received) == list(spans)  # every chunk delivered exactly once
    runs = np.concatenate([parts[a]["run"] for a, _ in spans])
    assert list(runs) == list(range(spec.size))
    ref = sweep(arm, spec, gains=GAINS, chunk=24, **options)
    got = {n: np.concatenate([parts[a][n] for a, _ in spans]) for n in parts[0]}
    got["within"] = ref.columns["within"]  # added by sweep(), not by a chunk
    assert table_csv({n: got[n] for n in ref.columns}) == table_csv(ref.columns)


def test_an_unreachable_scheduler_is_one_line_exit_2(capsys):
    from .cli_runner import run

    port = _free_port()  # nobody listens there
    code, out, err = run(
        capsys, "sweep", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9", "--vary", "scale=1:1:1",
        "--T", "0.1", "--scheduler", f"tcp://127.0.0.1:{port}",
    )  # fmt: skip
    if not HAVE_DASK:
        assert code == 2 and "pip install 'dask[distributed]'" in err
        return
    assert code == 2 and out == "" and err.count("\n") == 1
    assert f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port}" in err


def _cli(*argv: str) -> list[str]:
    return command(*argv)


@pytest.mark.parametrize("scheduler", ["inline", "threads", pytest.param("processes", marks=needs_dask)])
def test_ctrl_c_stops_a_sweep_promptly_and_writes_nothing(tmp_path, scheduler):
    out_csv = tmp_path / "table.csv"
    proc = subprocess.Popen(
        _cli("sweep", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9", "--monte-carlo", "20000",
             "--spread", "20", "--rate", "5000", "--quantize", "20000", "--scheduler", scheduler,
             "--workers", "2", "--progress", "lines", "--out", str(out_csv), "--plot",
             str(tmp_path / "fig.png")),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    # 20000 runs take many minutes: the signal goes once the first chunk of runs has reported
    out, err, latency = signal_when_running(proc, signal.SIGINT, unit="run")
    assert proc.returncode == 130 and last_line(err) == "frictobs: interrupted\n" and out == "", err
    assert latency < 20.0, latency  # a chunk of 32 runs at most, then the workers are stopped
    assert list(tmp_path.iterdir()) == []


class _Listener:
    """A TCP server on 127.0.0.1 that is not a Dask scheduler: ``silent`` accepts and sends
    nothing, ``banner`` sends a line of text at once (as SSH or SMTP servers do), ``http`` is
    Python's HTTP server (it waits for a request). Stopped by :meth:`close`."""

    def __init__(self, kind: str) -> None:
        import http.server
        import threading

        self.kind, self._conns = kind, []
        if kind == "http":
            self._http = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
            self.port = self._http.server_address[1]
            target = self._http.serve_forever
        else:
            self._sock = socket.socket()
            self._sock.bind(("127.0.0.1", 0))
            self._sock.listen(8)
            self._sock.settimeout(0.2)
            self.port = self._sock.getsockname()[1]
            self._stop = threading.Event()
            target = self._accept
        self._thread = threading.Thread(target=target, daemon=True)
        self._thread.start()

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except TimeoutError:
                continue
            self._conns.append(conn)
            if self.kind == "banner":
                conn.sendall(b"SSH-2.0-OpenSSH_9.6 not a dask scheduler\r\n")

    def close(self) -> None:
        if self.kind == "http":
            self._http.shutdown()
            self._http.server_close()
        else:
            self._stop.set()
            self._thread.join(5)
            self._sock.close()
        for c in self._conns:
            c.close()


@needs_dask
@pytest.mark.parametrize(
    ("kind", "why"),
    [
        ("silent", "nothing was received within 5 s of connecting"),
        ("http", "nothing was received within 5 s of connecting"),
        ("banner", "the first message announces 3256153323631825747 bytes, not a Dask handshake"),
    ],
)
def test_item13_a_server_that_is_not_dask_is_refused_in_one_line(kind, why):
    # before: the silent socket and the HTTP server hung forever in Client(); the banner made
    # dask.distributed allocate the 2.82 EiB its first 8 bytes announce ('SSH-2.0-' read as a
    # little-endian uint64 is 3256153323631825747). The subprocess is bounded by 120 s.
    server = _Listener(kind)
    try:
        address = f"tcp://127.0.0.1:{server.port}"
        proc = subprocess.run(
            _cli("sweep", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9", "--vary", "scale=1:1:1",
                 "--T", "0.1", "--quiet", "--scheduler", address),
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
    finally:
        server.close()
    assert int.from_bytes(b"SSH-2.0-", "little") == 3256153323631825747
    assert proc.returncode == 2 and proc.stdout == "", proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert f"no Dask scheduler at {address}: {why}" in proc.stderr


@needs_dask
def test_item13_a_scheduler_without_workers_is_refused_in_one_line(capsys, arm, monkeypatch):
    from frictobs.errors import InputError
    from frictobs.sweep import schedulers

    monkeypatch.setattr(schedulers, "CONNECT_TIMEOUT", 1.0)
    cluster = _Cluster(0)
    try:
        with pytest.raises(InputError, match=r"has no worker \(none joined within 1 s\)") as info:
            sweep(arm, SweepSpec(axes=(), monte_carlo=2, spread=0.1), gains=GAINS, scheduler=cluster.address,
                  T=0.1)  # fmt: skip
    finally:
        cluster.stop()
    assert f"dask worker {cluster.address}" in str(info.value)


@pytest.mark.parametrize("scheduler", ["threads", pytest.param("processes", marks=needs_dask)])
def test_item14_more_chunks_than_in_flight_give_the_inline_table(arm, reference, scheduler):
    # 12 one-run chunks on 1 worker: 4 chunks are submitted ahead, the rest as they complete
    got = sweep(arm, SPEC, gains=GAINS, chunk=1, scheduler=scheduler, workers=1, **OPTIONS)
    assert table_csv(got.columns) == reference
