"""Where the cases run: a local process pool (the default) or Ray tasks.

Both engines take cases from an iterator, keep a bounded number in flight (twice the number of
workers, so a worker never waits for the parent and a stop leaves little unfinished) and hand
each row to `on_row(row)` in the calling thread as soon as its case finishes, in whatever
order the cases finish. A stop (KeyboardInterrupt, which SIGINT and SIGTERM raise in
`srb-jump`) ends dispatching at once: the cases in flight are dropped (their workers are
terminated or their tasks cancelled), the rows handed over so far are all there is.

Workers run with `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` (a sweep uses no ROS, but nothing
it starts may talk DDS beyond this machine) and with one BLAS/OpenMP thread each: a case is
one core's work, and library threads on top of one worker per core slow every case down.

The process pool starts its workers with `spawn` (no CasADi or MuJoCo state is inherited), and
the workers ignore SIGINT: Ctrl-C in a terminal reaches the whole process group, and it is the
parent that decides what stops. Each worker keeps its planner between cases (tasks._PLANNERS).

Ray: `ray.init(address=...)` joins a running cluster (the package must be installed on its
nodes); `local` starts a Ray instance on this machine with `workers` CPUs, no dashboard and
no usage reporting. One remote task per case (num_cpus=1); Ray reuses its worker processes,
so they keep their planners too.
"""

import contextlib
import functools
import multiprocessing
import os
import signal
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from sim_bridge.sweep.tasks import run_case

# Environment every worker process gets (unless the user set the variable already).
WORKER_ENV = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "OMP_NUM_THREADS": "1",
              "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
IN_FLIGHT_PER_WORKER = 2
# A local Ray has no dashboard to show task events and metrics: collecting them only takes
# CPU from the cases on a small machine.
LOCAL_RAY_CONFIG = {"task_events_report_interval_ms": 0,
                    "metrics_report_interval_ms": 3_600_000}
POLL_S = 0.25  # longest a stop waits to be noticed while no case finishes



def _fill(pending, todo, limit, submit):
    """Submit cases from `todo` until `limit` are in flight; pending maps handle -> case."""
    while len(pending) < limit:
        case = next(todo, None)
        if case is None:
            return
        pending[submit(case)] = case

class SweepError(RuntimeError):
    """A sweep could not go on (a worker died or raised); finished rows are kept."""


@contextlib.contextmanager
def worker_environment():
    """os.environ with WORKER_ENV filled in, for the processes started inside the block."""
    added = {k: v for k, v in WORKER_ENV.items() if k not in os.environ}
    os.environ.update(added)
    try:
        yield dict(os.environ)
    finally:
        for key in added:
            os.environ.pop(key, None)


def _init_worker():
    # The parent stops the sweep; a worker killed by the terminal's Ctrl-C would only print a
    # traceback and lose its case.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class ProcessEngine:
    """A pool of `workers` local processes (concurrent.futures, spawn)."""

    name = "process pool"

    def __init__(self, workers):
        """Run up to `workers` cases at a time."""
        self.workers = int(workers)
        self.startup_s = 0.0
        self._pool = None

    def describe(self):
        """Where the cases run, for messages."""
        return f"the process pool ({self.workers} workers)"

    def __enter__(self):
        """Start the pool (its processes start with the first cases)."""
        t0 = time.perf_counter()
        ctx = multiprocessing.get_context("spawn")
        self._env = worker_environment()
        self._env.__enter__()  # kept while the pool may start or replace workers
        self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx,
                                         initializer=_init_worker)
        self.startup_s = time.perf_counter() - t0
        return self

    def __exit__(self, exc_type, exc, tb):
        """Shut the pool down; after an error or a stop, terminate its workers at once."""
        pool, self._pool = self._pool, None
        try:
            if exc_type is None:
                pool.shutdown(wait=True)
            else:
                _terminate(pool)
        finally:
            self._env.__exit__(None, None, None)
        return False

    def run(self, cases, on_row):
        """Run every case of the iterable; on_row(row) for each as it finishes."""
        pending = {}
        fill = functools.partial(_fill, pending, iter(cases), IN_FLIGHT_PER_WORKER * self.workers,
                                 lambda case: self._pool.submit(run_case, case))

        fill()
        while pending:
            done, _ = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
            for future in done:
                case = pending.pop(future)
                try:
                    row = future.result()
                except BrokenProcessPool as exc:
                    raise SweepError(f"a worker process died while running cases ({exc}); "
                                     "the finished rows are kept, --resume runs the rest") \
                        from None
                except Exception as exc:
                    raise SweepError(f"case {case.case_id} ({case.label()}): the worker "
                                     f"raised {type(exc).__name__}: {exc}") from exc
                on_row(row)
            fill()


def _terminate(pool):
    """Stop a pool now: drop queued cases, end its worker processes, reap them."""
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=5.0)
        if proc.is_alive():
            proc.kill()
            proc.join(timeout=5.0)


def _ready():
    """An empty task: its return means a Ray worker process is up."""
    return os.getpid()


class RayEngine:
    """Ray tasks, one per case, on a cluster (`address`) or a local Ray (`address="local"`)."""

    name = "ray"

    def __init__(self, address, workers=None):
        """Join `address` (or start a local Ray with `workers` CPUs)."""
        self.address = address
        self.workers = workers
        self.startup_s = 0.0
        self._started = False
        self._ray = None

    def describe(self):
        """Where the cases run, for messages."""
        where = "a local Ray" if self.address == "local" else f"the Ray cluster {self.address}"
        return where + (f" ({self.workers} CPUs)" if self.workers else "")

    def __enter__(self):
        """Connect to (or start) Ray; measured as start-up time."""
        t0 = time.perf_counter()
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        import ray

        self._ray = ray
        self._env = worker_environment()
        env = self._env.__enter__()
        env_vars = {k: env[k] for k in WORKER_ENV}
        try:
            if self.address == "local":
                ray.init(num_cpus=int(self.workers or os.cpu_count() or 1),
                         include_dashboard=False, runtime_env={"env_vars": env_vars},
                         log_to_driver=True, configure_logging=False,
                         _system_config=LOCAL_RAY_CONFIG)
            else:
                ray.init(address=self.address, runtime_env={"env_vars": env_vars},
                         configure_logging=False)
        except Exception as exc:
            self._env.__exit__(None, None, None)
            raise SweepError(f"--ray {self.address}: Ray did not start or connect: "
                             f"{type(exc).__name__}: {exc}") from None
        self._started = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.workers = int(self.workers) if self.workers else cpus
        # Ray starts its worker processes after init returns; wait for them here (one empty
        # task per CPU) so that Ray's own start-up is not counted as the first cases' time.
        ready = ray.remote(num_cpus=1)(_ready)
        ray.get([ready.remote() for _ in range(min(self.workers, cpus))])
        self.startup_s = time.perf_counter() - t0
        return self

    def __exit__(self, exc_type, exc, tb):
        """Disconnect (a local Ray is shut down with it)."""
        try:
            if self._started:
                self._ray.shutdown()
        finally:
            self._env.__exit__(None, None, None)
        return False

    def run(self, cases, on_row):
        """Run every case as a Ray task; on_row(row) for each as it finishes."""
        ray = self._ray
        remote = ray.remote(num_cpus=1, max_retries=0)(run_case)
        pending = {}
        fill = functools.partial(_fill, pending, iter(cases), IN_FLIGHT_PER_WORKER * self.workers,
                                 remote.remote)

        try:
            fill()
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_S)
                for ref in ready:
                    case = pending.pop(ref)
                    try:
                        row = ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        raise SweepError(f"case {case.case_id} ({case.label()}): the Ray task "
                                         f"failed: {type(exc).__name__}: "
                                         f"{str(exc).splitlines()[0] if str(exc) else ''}") \
                            from None
                    on_row(row)
                fill()
        finally:
            for ref in pending:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)
