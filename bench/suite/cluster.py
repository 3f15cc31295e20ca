"""The Dask cluster a suite runs on: an embedded LocalCluster (one worker process per GPU) or an existing one at
--scheduler (its address checked, and probed before anything is written), and its GPU workers."""
from __future__ import annotations

import argparse
import contextlib
import logging
import os
import time
import warnings
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from ..errors import BenchError, one_line

#: Seconds to reach a --scheduler (its answer included: a server that accepts and never speaks is refused in
#: this time), and for a GPU worker to join.
CONNECT_TIMEOUT = 20


WORKER_TIMEOUT = 60


#: The schemes of a scheduler on other machines (distributed.comm); inproc:// lives inside one process.
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss")


#: The most worker processes an embedded cluster gets: one a CPU core (each draws and times on its own).
MAX_WORKERS = max(os.cpu_count() or 1, 1)


def _has_bokeh() -> bool:
    """Whether bokeh, which the Dask dashboard needs, is importable (run on the scheduler)."""
    import importlib.util
    return importlib.util.find_spec("bokeh") is not None


def scheduler_address(text: str) -> str:
    """--scheduler: a Dask scheduler's address, SCHEME://HOST:PORT (HOST:PORT means tcp://), checked before
    anything is made; returned with its scheme."""
    from distributed.comm.addressing import parse_address, parse_host_port
    form = f"a Dask scheduler's address such as tcp://10.0.0.5:8786 (SCHEME://HOST:PORT, SCHEME one of " \
           f"{', '.join(SCHEDULER_SCHEMES)})"
    try:
        scheme, location = parse_address(text.strip(), strict=False)
        if scheme not in SCHEDULER_SCHEMES:
            raise ValueError(f"{scheme}:// is not a scheme of a scheduler on other machines")
        host, port = parse_host_port(location)
    except (ValueError, TypeError) as e:
        raise argparse.ArgumentTypeError(f"--scheduler takes {form}; got {text!r} ({e})") from None
    if not host or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"--scheduler takes {form}; got {text!r} (no host, or a port outside "
                                         "1..65535)")
    return f"{scheme}://{location}"


_HOW_TO_START = ("start one with `dask scheduler` and its workers with `dask worker ADDRESS --resources GPU=1 "
                 "--nthreads 1`")


def probe_scheduler(address: str, timeout: float) -> None:
    """Refuse (BenchError), within `timeout` seconds, an address where no Dask scheduler answers: Client's own
    timeout bounds the connection, not a server that accepts it and never speaks."""
    import asyncio

    from distributed.core import rpc

    async def identity():
        async with rpc(address) as remote:
            return await remote.identity()
    try:
        found = asyncio.run(asyncio.wait_for(identity(), timeout))
    except Exception as e:  # refused, timed out, or not the Dask protocol: all mean no scheduler there
        why = f"no answer in {timeout:g} s" if isinstance(e, TimeoutError) else one_line(e) or type(e).__name__
        raise BenchError(f"--scheduler {address}: no Dask scheduler answers there ({why}); {_HOW_TO_START}") \
            from None
    if not isinstance(found, dict) or found.get("type") != "Scheduler":
        raise BenchError(f"--scheduler {address}: a Dask {found.get('type') if isinstance(found, dict) else '?'} "
                         f"answers there, not a scheduler; give the scheduler's address")


@contextlib.contextmanager
def cluster(scheduler: str | None, workers: int):
    """A Dask client: of the cluster at `scheduler`, else of an embedded LocalCluster of `workers` worker
    processes, one thread each, each with the resource GPU=1. Yields (client, description)."""
    from distributed import Client, LocalCluster
    if scheduler:
        probe_scheduler(scheduler, CONNECT_TIMEOUT)
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as e:
            raise BenchError(f"--scheduler {scheduler}: no Dask scheduler answers there ({one_line(e)}); "
                             f"{_HOW_TO_START}") from None
        with client:
            yield client, f"the Dask cluster at {scheduler}"
        return
    # Its workers' own logs are silenced: a task's error and traceback are in its slice's log.txt and the table.
    # Each worker process runs dask_setup below first (a Dask preload).
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, resources={"GPU": 1},
                      dashboard_address=":0", silence_logs=logging.CRITICAL, preload=[__name__]) as local, \
            Client(local) as client:
        yield client, f"an embedded Dask cluster of {workers} worker process(es), GPU=1 each"


def dask_setup(worker) -> None:
    """Run in each worker process of the embedded cluster as it starts (Dask's preload hook): SIGINT ends the
    worker at once and quietly, as SIGTERM does. Ctrl-C on a terminal goes to every process of the foreground
    group, the workers too, where Python's KeyboardInterrupt made a worker close as it could: one that managed it
    before the cluster gave up on it printed its traceback (multiprocessing does) beside the command's one line,
    and one still drawing could die in GL as the interpreter shut down. The command, which owns the workers,
    takes the Ctrl-C itself, keeps what they saved and closes the cluster."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def gpu_workers(client, timeout: float = WORKER_TIMEOUT) -> dict:
    """The workers offering the GPU resource, waiting up to `timeout` for one; warns where several share a
    host (their timings would overlap on its GPU)."""
    deadline = time.monotonic() + timeout
    while True:
        workers = client.scheduler_info(n_workers=-1).get("workers", {})
        gpu = {a: w for a, w in workers.items() if (w.get("resources") or {}).get("GPU", 0) >= 1}
        if gpu:
            break
        if time.monotonic() > deadline:
            raise BenchError(f"no worker with the GPU resource joined in {timeout:.0f} s ({len(workers)} without "
                             "it); start workers with `dask worker ADDRESS --resources GPU=1 --nthreads 1`")
        time.sleep(0.5)
    hosts = Counter(w.get("host") for w in gpu.values())
    for host, n in sorted(hosts.items()):
        if n > 1:
            warnings.warn(f"{n} GPU workers on host {host}: their cases are timed at the same time on one machine "
                          "and slow each other; give one worker per GPU for timings to report", stacklevel=2)
    return gpu


def dashboard_line(client) -> str:
    services = client.scheduler_info(n_workers=0).get("services", {})
    if "dashboard" in services and client.run_on_scheduler(_has_bokeh):
        return f"Dask dashboard: {client.dashboard_link}"
    return "Dask dashboard: none (bokeh is not installed where the scheduler runs; `pip install bokeh` adds it)"


@dataclass(frozen=True)
class ClusterSpec:
    """Where a suite runs: the cluster at `scheduler` (an address scheduler_address() checked), else an embedded
    LocalCluster of `workers` worker processes."""

    scheduler: str | None = None
    workers: int = 1


@dataclass
class Connection:
    """A Dask client ready for a suite's tasks: its description, its GPU workers, and the LOD cache the workers
    share (DIR/cache on an existing cluster, whose machines share DIR's disk; this machine's otherwise)."""

    client: object
    described: str
    cache: Path


@contextlib.contextmanager
def connected(spec: ClusterSpec, out: Path, log):
    """The cluster (cluster()) once a GPU worker is there, as a Connection; nothing is written before."""
    import meshes.cache
    scheduler = spec.scheduler
    with cluster(scheduler, spec.workers) as (client, described):
        found = gpu_workers(client)
        log(f"{described}: {len(found)} GPU worker(s): {', '.join(sorted(found))}")
        log(dashboard_line(client))
        yield Connection(client, described, out / "cache" if scheduler else meshes.cache.cache_dir().resolve())
