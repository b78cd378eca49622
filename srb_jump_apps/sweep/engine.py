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

Nothing the sweep starts outlives it, however it ends (`kill -9` included). A pool worker
watches the pipe multiprocessing keeps from the parent (EOF: the parent is gone) and exits;
on Linux the kernel also sends it SIGKILL when the parent dies (PR_SET_PDEATHSIG), which
works while the worker is inside a long C call that holds the GIL. The multiprocessing
resource tracker then sees EOF on its own pipe and exits. A local Ray's gcs_server and
raylet share the driver's fate (Ray sets PR_SET_PDEATHSIG on them), but the workers and agents
the raylet starts, if the driver dies while they start, live on for up to a minute; so a local
Ray runs with a `Reaper`: a small process in a session of its own that holds a pipe from the
driver and, at EOF, SIGKILLs the processes that carry the sweep's token in their environment
(REAPER_VAR) and their children. Ray's core also replaces the driver's SIGTERM handler; the
sweep's is put back, so that SIGTERM stops a Ray sweep as it stops a pool sweep.

Only the parent writes rows (`on_row` runs in the calling thread): a worker killed mid-case
loses that case, which --resume runs again, and cannot write a row once the parent is gone.
"""

import contextlib
import functools
import multiprocessing
import multiprocessing.connection
import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from srb_jump_apps.sweep.tasks import run_case

# Environment every worker process gets (unless the user set the variable already).
WORKER_ENV = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "OMP_NUM_THREADS": "1",
              "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
IN_FLIGHT_PER_WORKER = 2
# A local Ray has no dashboard to show task events and metrics: collecting them only takes
# CPU from the cases on a small machine.
LOCAL_RAY_CONFIG = {"task_events_report_interval_ms": 0,
                    "metrics_report_interval_ms": 3_600_000}
POLL_S = 0.25  # longest a stop waits to be noticed while no case finishes
# The environment variable that marks the processes of one local Ray for its reaper.
REAPER_VAR = "SRB_JUMP_SWEEP_RAY"
REAP_S = 10.0  # longest the reaper goes on killing (processes that fork while it kills)
REAPER_POLL_S = 0.25  # how often the reaper looks for new processes (~2 ms of CPU a look)
PR_SET_PDEATHSIG = 1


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
    exit_with_parent()


def exit_with_parent():
    """In a multiprocessing child: exit as soon as the parent process is gone, by any signal.

    Two ways, either enough: the kernel's SIGKILL on the parent's death (Linux; it follows the
    parent *thread* that started the child, which for the pool is the thread that submits the
    cases and outlives the pool), and a daemon thread that waits for EOF on the pipe that only
    the parent holds open (multiprocessing's parent sentinel; any OS, but it needs the GIL).
    """
    parent = multiprocessing.parent_process()
    if parent is None:
        return
    _set_parent_death_signal(signal.SIGKILL)
    if os.getppid() != parent.pid:   # the parent died before the line above
        os._exit(1)
    threading.Thread(target=_exit_at_eof, args=(parent.sentinel,), daemon=True,
                     name="exit-with-parent").start()


def _exit_at_eof(sentinel):
    multiprocessing.connection.wait([sentinel])
    # Not sys.exit: the main thread may be mid-case, and the row it would return has no
    # one to take it.
    os._exit(1)


def _set_parent_death_signal(signum):
    """prctl(PR_SET_PDEATHSIG, signum) on Linux; False where it is not available."""
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signum), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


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


def _python_handlers(*signums):
    """{signal: its Python handler now}; empty outside the main thread, where none can be set."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    handlers = {signum: signal.getsignal(signum) for signum in signums}
    return {signum: h for signum, h in handlers.items() if h is not None}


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
        self._reaper = None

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
            self._connect(env_vars)
            cpus = int(ray.cluster_resources().get("CPU", 1))
            self.workers = int(self.workers) if self.workers else cpus
            # Ray starts its worker processes after init returns; wait for them here (one
            # empty task per CPU) so that Ray's own start-up is not counted as the first
            # cases' time.
            ready = ray.remote(num_cpus=1)(_ready)
            ray.get([ready.remote() for _ in range(min(self.workers, cpus))])
        except BaseException as exc:
            # A stop or an error while Ray starts: no `with` block will call __exit__.
            self.__exit__(type(exc), exc, exc.__traceback__)
            raise
        self.startup_s = time.perf_counter() - t0
        return self

    def _connect(self, env_vars):
        ray = self._ray
        handlers = _python_handlers(signal.SIGINT, signal.SIGTERM)
        try:
            if self.address == "local":
                # Before Ray starts a process: each one inherits the token from os.environ.
                self._reaper = Reaper.start()
                ray.init(num_cpus=int(self.workers or os.cpu_count() or 1),
                         include_dashboard=False, runtime_env={"env_vars": env_vars},
                         log_to_driver=True, configure_logging=False,
                         _system_config=LOCAL_RAY_CONFIG)
            else:
                ray.init(address=self.address, runtime_env={"env_vars": env_vars},
                         configure_logging=False)
        except Exception as exc:
            raise SweepError(f"--ray {self.address}: Ray did not start or connect: "
                             f"{type(exc).__name__}: {exc}") from None
        finally:
            # Ray's core puts its own SIGTERM handler in the driver (it prints a stack and
            # ends the process): put back the one that stops the sweep and keeps its rows.
            for signum, handler in handlers.items():
                signal.signal(signum, handler)
            # Also after a failed or interrupted init, which may have started processes.
            self._started = ray.is_initialized() or self._reaper is not None

    def __exit__(self, exc_type, exc, tb):
        """Disconnect (a local Ray is shut down with it)."""
        try:
            if self._started:
                self._started = False
                # After an error, the error is what to report, not a failed shutdown.
                with contextlib.suppress(Exception) if exc_type else contextlib.nullcontext():
                    self._ray.shutdown()
        finally:
            self._stop_reaper()   # and with it whatever of the local Ray is still there
            self._env.__exit__(None, None, None)
        return False

    def _stop_reaper(self):
        reaper, self._reaper = self._reaper, None
        if reaper is not None:
            reaper.stop()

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
            # A local Ray's shutdown ends its workers. Force-cancelling them first races with
            # tasks that are just finishing, and Ray's core then fails a check and aborts the
            # driver, rows and all.
            if self.address != "local":
                for ref in pending:
                    with contextlib.suppress(Exception):
                        ray.cancel(ref, force=True)


class Reaper:
    """A process that SIGKILLs the processes of a local Ray once this one is gone.

    `Reaper.start()` puts REAPER_VAR=<token> in os.environ, so that the processes started
    from now on carry it, and starts the reaper with a pipe to it. The reaper takes as this
    sweep's every process whose environment holds the token, and every child of one it took
    (a process that rewrites its title, as Ray's agents do, can overwrite the environment
    /proc shows; its parent gives it away). It looks every REAPER_POLL_S until EOF on the
    pipe, which comes when this process closes it (`stop()`) or dies, by any signal; then it
    kills them all. It runs in a session of its own: a Ctrl-C or hang-up for the terminal's
    process group does not reach it. Linux only (it reads /proc); elsewhere a no-op.
    """

    def __init__(self, token, proc):
        """Use Reaper.start()."""
        self.token = token
        self._proc = proc

    @classmethod
    def start(cls):
        """Mark the processes started from now on and start their reaper."""
        token = f"{os.getpid()}-{uuid.uuid4().hex}"
        proc = None
        if os.path.isdir("/proc/self"):
            root = str(Path(__file__).resolve().parents[2])   # the folder of sim_bridge/
            code = ("import sys; sys.path.insert(0, sys.argv[1]); "
                    "from srb_jump_apps.sweep.engine import reap_main; reap_main(sys.argv[2])")
            env = {k: v for k, v in os.environ.items() if k != REAPER_VAR}
            proc = subprocess.Popen([sys.executable, "-I", "-c", code, root, token],
                                    stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                    env=env, start_new_session=True)
        os.environ[REAPER_VAR] = token
        return cls(token, proc)

    def stop(self, timeout=REAP_S + 5.0):
        """Unmark, let the reaper kill what is left of the marked processes, wait for it."""
        if os.environ.get(REAPER_VAR) == self.token:
            del os.environ[REAPER_VAR]
        proc, self._proc = self._proc, None
        if proc is None:
            return
        proc.stdin.close()
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def reap_main(token):
    """The reaper process: track the processes marked `token` until EOF on stdin, kill them."""
    import select

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    procs = Marked(f"{REAPER_VAR}={token}", spare={os.getpid(), os.getppid()})
    stdin = sys.stdin.fileno()
    while True:
        procs.scan()
        readable, _, _ = select.select([stdin], [], [], REAPER_POLL_S)
        if readable and not os.read(stdin, 4096):
            break
    procs.kill_all()


class Marked:
    """The processes whose environment holds `entry` ("NAME=value"), and their descendants."""

    def __init__(self, entry, spare=()):
        """Processes in `spare` (pids) are never taken."""
        self.needle = entry.encode()
        self.spare = set(spare)
        self.ours = {}          # pid -> start time (a pid the system reuses is someone else)
        self._unmarked = set()  # (pid, start time) seen once, not ours
        self._other = set()     # ... and seen twice: not ours, no need to read it again

    def scan(self):
        """Take the marked processes and the children of taken ones; returns the live ones."""
        table = _process_table()

        def taken(pid):
            return pid in table and self.ours.get(pid) == table[pid][1]

        new = [pid for pid, (_, start, _) in table.items() if pid not in self.spare
               and not taken(pid) and (pid, start) not in self._other]
        for pid in new:
            if self._marked(pid):
                self.ours[pid] = table[pid][1]
        grew = True
        while grew:   # until no child of a taken process is left out
            grew = False
            for pid in new:
                if not taken(pid) and taken(table[pid][0]):
                    self.ours[pid] = table[pid][1]
                    grew = True
        for pid in new:
            # Between fork and exec a child shows its parent's environment: one look that
            # finds no mark is not enough to pass it over for good.
            key = (pid, table[pid][1])
            if taken(pid):
                self._unmarked.discard(key)
            elif key in self._unmarked:
                self._unmarked.discard(key)
                self._other.add(key)
            else:
                self._unmarked.add(key)
        return [pid for pid in self.ours if taken(pid) and table[pid][2] not in "ZXx"]

    def kill_all(self, timeout=REAP_S):
        """SIGKILL every process taken until a scan finds none alive; returns how many."""
        killed = set()
        deadline = time.monotonic() + timeout
        while True:
            alive = self.scan()
            for pid in alive:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.kill(pid, signal.SIGKILL)
                    killed.add(pid)
            if not alive or time.monotonic() > deadline:
                return len(killed)
            time.sleep(0.05)

    def _marked(self, pid):
        try:
            with open(f"/proc/{pid}/environ", "rb") as fh:
                return self.needle in fh.read().split(b"\0")
        except OSError:
            return False


def _process_table():
    """{pid: (parent pid, start time, state)} of every process, from /proc."""
    table = {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat", "rb") as fh:
                data = fh.read()
        except OSError:
            continue
        fields = data[data.rindex(b")") + 2:].split()   # the name may hold spaces
        table[int(name)] = (int(fields[1]), int(fields[19]), fields[0].decode())
    return table
