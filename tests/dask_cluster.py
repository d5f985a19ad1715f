"""A dask.distributed cluster on loopback for tests and benchmarks: the programs a user starts.

    c = Cluster(tmp_dir); c.start_scheduler(); c.start_worker("w1"); c.wait_for_workers(1)
    ... native.distributed.render(scene, settings, c.address) ...
    c.close()            # SIGKILLs every process it started (each in its own session)

The scheduler is `python -m distributed.cli.dask_scheduler` on 127.0.0.1 with a free port (read
from its --scheduler-file); each worker is `python -m distributed.cli.dask_worker ADDRESS
--nthreads 1` (a nanny process and the worker process it starts) with the repository on
PYTHONPATH, or without it (with_core=False) to stand for a machine without the core. Logs go to
tmp_dir/NAME.log.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
START_TIMEOUT = 60.0          # s for a scheduler or a worker process to come up (the machine is shared)


class Cluster:
    """A dask scheduler and workers as subprocesses (own sessions, killed at close)."""

    def __init__(self, tmp):
        self.tmp = tmp
        self.procs = []
        self.address = None

    def _spawn(self, args, env, name, cwd):
        log = open(os.path.join(self.tmp, f"{name}.log"), "w")
        p = subprocess.Popen([sys.executable, "-m", *args], stdout=log, stderr=subprocess.STDOUT, env=env,
                             cwd=cwd, start_new_session=True)
        self.procs.append((p, log))
        return p

    def start_scheduler(self):
        sched_file = os.path.join(self.tmp, "scheduler.json")
        self._spawn(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
                     "--dashboard-address", "127.0.0.1:0", "--scheduler-file", sched_file], self._env(True),
                    "scheduler", self.tmp)
        deadline = time.monotonic() + START_TIMEOUT
        while not os.path.exists(sched_file):
            assert time.monotonic() < deadline, "the dask scheduler did not start"
            time.sleep(0.1)
        while self.address is None:
            try:
                with open(sched_file) as f:
                    self.address = json.load(f)["address"]
            except (ValueError, KeyError):
                assert time.monotonic() < deadline, "the dask scheduler did not start"
                time.sleep(0.1)

    def _env(self, with_core):
        env = dict(os.environ)
        path = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p and os.path.abspath(p) != REPO]
        env["PYTHONPATH"] = os.pathsep.join(([REPO] if with_core else []) + path)
        env["OMP_NUM_THREADS"] = "1"
        return env

    def start_worker(self, name, with_core=True, env=None):
        # cwd: `python -m` puts it on sys.path, so a worker without the core runs outside the repo.
        return self._spawn(["distributed.cli.dask_worker", self.address, "--nthreads", "1", "--name", name,
                            "--dashboard-address", "127.0.0.1:0", "--death-timeout", "60"],
                           {**self._env(with_core), **(env or {})}, name, REPO if with_core else self.tmp)

    def client(self):
        from distributed import Client
        return Client(self.address, timeout=START_TIMEOUT, set_as_default=False)

    def wait_for_workers(self, n):
        with self.client() as c:
            c.wait_for_workers(n, timeout=START_TIMEOUT)

    def close(self):
        for p, log in reversed(self.procs):
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGKILL)        # the process and the worker it started
                except ProcessLookupError:
                    pass
            p.wait(timeout=30)
            log.close()
