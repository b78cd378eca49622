"""Compiled jump NLPs: the NLP's functions as C, compiled once per machine and cached.

A built NLP (one transcription: robot, formulation, knot counts, cost weights) is turned into
one shared library per solver: CasADi generates the C of the functions that solver evaluates
(`Function.generate_dependencies`: objective, constraints, their gradient and Jacobian, the
Lagrangian's Hessian) and the system C compiler builds it. The library and the
transcription's numbers (`Transcription.runtime_copy`: layouts, bounds, the plan extraction
Function) go into a cache folder under a key that hashes everything the NLP is made of: the
robot's parameters and leg kinematics, the transcription's settings, the contact schedule, the
cost weights, the planner core's source, CasADi's version, the compiler and its flags.

A later process loads both in tens of milliseconds instead of building the NLP (about 1 s),
and the compiled functions evaluate several times faster than CasADi's interpreted SX
functions. fatrop gets the stage structure it detected in the interpreted NLP
(`Transcription.stage_structure`), so both paths solve the same problem to the same iterates.

Environment:

- SRB_JUMP_COMPILED_NLP: "auto" (default): load from the cache, compile on a miss when a C
  compiler is found; "cached": load from the cache, never compile; "off": interpreted only.
- SRB_JUMP_CACHE_DIR: the cache folder (default $XDG_CACHE_HOME/srb_jump_planner, else
  ~/.cache/srb_jump_planner).
- CC: the C compiler (default cc, then gcc); SRB_JUMP_CFLAGS: its optimisation flags
  (default -Og: about twice the speed of -O0's functions; -O1's speed, within a few per cent,
  in about 80 % of its compile time, since GCC's register allocation over the huge generated
  functions is most of the compile and -Og does less of it).
"""

import functools
import hashlib
import json
import os
import pickle
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

MODES = ("auto", "cached", "off")
FORMAT = 1                  # of a cache entry; a new one makes old entries misses
DEFAULT_CFLAGS = "-Og"
FALLBACK_CFLAGS = ["-O0"]
TRANSCRIPTION_FILE = "transcription.pickle"
META_FILE = "meta.json"
# Attributes of a runtime transcription that the loading process supplies itself: the live
# robot (with its compiled MJCF) and the model built on it.
LIVE_ATTRIBUTES = ("robot", "model")


def mode():
    """The compiled-NLP mode of this process (SRB_JUMP_COMPILED_NLP)."""
    value = os.environ.get("SRB_JUMP_COMPILED_NLP", "auto").strip().lower() or "auto"
    if value not in MODES:
        raise ValueError(f"SRB_JUMP_COMPILED_NLP: '{value}' is not one of {', '.join(MODES)}")
    return value


def cache_dir():
    """The cache folder of compiled NLPs (created on first write)."""
    explicit = os.environ.get("SRB_JUMP_CACHE_DIR")
    if explicit:
        return Path(explicit).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "srb_jump_planner"


def compiler():
    """The C compiler's path, or None when the machine has none."""
    name = os.environ.get("CC")
    if name:
        return shutil.which(name)
    return shutil.which("cc") or shutil.which("gcc")


def cflags():
    """Optimisation flags of the compiled functions."""
    return os.environ.get("SRB_JUMP_CFLAGS", DEFAULT_CFLAGS).split()


@functools.lru_cache(maxsize=None)
def _compiler_id(cc):
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
        return out.stdout.splitlines()[0] if out.stdout else cc
    except (OSError, subprocess.SubprocessError):
        return cc


@functools.lru_cache(maxsize=1)
def _source_digest():
    """Hash of the planner core's source: any change to it makes a new NLP."""
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def nlp_key(robot, legs, settings, solvers, cc):
    """The cache key of one NLP: a hex digest of all it is made of.

    robot: the RobotConfig (its repr holds every number the planner reads); legs: the repr
    of its leg kinematics ("" without an MJCF model); settings: the transcription's
    constructor arguments (JSON-able); solvers: the solver names to compile; cc: the
    compiler's path.
    """
    parts = {"format": FORMAT, "casadi": ca.__version__, "python": sys.version.split()[0],
             "machine": platform.machine(), "compiler": _compiler_id(cc), "cflags": cflags(),
             "source": _source_digest(), "robot": repr(robot), "legs": legs,
             "settings": settings, "solvers": list(solvers)}
    text = json.dumps(parts, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


@dataclass
class CachedNlp:
    """A cache entry: the folder, the runtime transcription, a library per solver."""

    folder: Path
    transcription: object
    libraries: dict         # solver name -> shared library path
    meta: dict


def library_name(solver):
    """File name of a solver's shared library in a cache entry."""
    return f"{solver}.so"


def load(key, solvers, robot, model):
    """The cache entry of `key` holding every solver of `solvers`, or None (a miss).

    An entry that cannot be read is removed (it is compiled again).
    """
    folder = cache_dir() / "nlp" / key
    if not folder.is_dir():
        return None
    try:
        meta = json.loads((folder / META_FILE).read_text())
        with open(folder / TRANSCRIPTION_FILE, "rb") as fh:
            transcription = pickle.load(fh)
        libraries = {s: folder / library_name(s) for s in solvers}
        if meta.get("format") != FORMAT or not all(p.is_file() for p in libraries.values()):
            raise ValueError("incomplete entry")
    except (OSError, ValueError, pickle.UnpicklingError, EOFError, AttributeError, ImportError,
            TypeError) as exc:
        warn(f"compiled NLP {folder} is unreadable ({exc}); it is compiled again")
        discard(folder)
        return None
    transcription.robot, transcription.model = robot, model
    return CachedNlp(folder=folder, transcription=transcription, libraries=libraries,
                     meta=meta)


def discard(folder):
    """Remove a cache entry (unreadable or not loading)."""
    shutil.rmtree(folder, ignore_errors=True)


def compile_nlp(key, transcription, solver_functions, primary, progress=None):
    """Compile each solver's functions and store them with `transcription` under `key`.

    solver_functions: {name: nlpsol Function}. Returns the entry's folder, or None when the
    compiler failed (the reason goes to `progress`).

    Each function the solver evaluates is a C file of its own, and the files compile side
    by side (one compiler process per core, the largest first): the Lagrangian's Hessian
    alone is about 40 % of the code. The `primary` solver's functions get the optimisation
    flags (`cflags`), the fallback's -O0 (it runs rarely; still about 3x the interpreted
    speed). The entry is written to a temporary folder and renamed into place, so a reader
    never sees half of it and two processes compiling the same NLP do not mix their files.
    """
    say = progress or warn
    cc = compiler()
    if cc is None:
        say("no C compiler found (cc, gcc or $CC): the NLP stays interpreted")
        return None
    root = cache_dir() / "nlp"
    root.mkdir(parents=True, exist_ok=True)
    final = root / key
    work = Path(tempfile.mkdtemp(prefix=f".{key}-", dir=root))
    t0 = time.perf_counter()
    try:
        return _compile_into(work, final, key, transcription, solver_functions, primary,
                             cc, say, t0)
    except (OSError, RuntimeError, pickle.PicklingError) as exc:
        say(f"compiling the NLP failed, it stays interpreted: {exc}")
        return None
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _compile_into(work, final, key, transcription, solver_functions, primary, cc, say, t0):
    """compile_nlp's work in the temporary folder `work`; the entry's folder or None."""
    jobs, objects = [], {}
    for name, solver in solver_functions.items():
        flags = cflags() if name == primary else FALLBACK_CFLAGS
        objects[name] = []
        for fn in [solver.oracle()] + [solver.get_function(f) for f in
                                       solver.get_function()]:
            source = work / f"{name}_{fn.name()}.c"
            generator = ca.CodeGenerator(source.name, {"with_header": False})
            generator.add(fn)
            generator.generate(str(work) + os.sep)
            obj = source.with_suffix(".o")
            objects[name].append(str(obj))
            jobs.append((source.stat().st_size,
                         [cc, *flags, "-fPIC", "-c", str(source), "-o", str(obj)]))
    failed = _run_jobs([cmd for _, cmd in sorted(jobs, key=lambda j: -j[0])])
    for name, objs in objects.items():
        if not failed:
            failed = _run_jobs([[cc, "-shared", *objs, "-o",
                                 str(work / library_name(name)), "-lm"]])
    if failed:
        say("compiling the NLP failed, it stays interpreted: " + failed)
        return None
    for path in work.glob("*.[co]"):
        path.unlink()
    runtime = transcription.runtime_copy()
    for attribute in LIVE_ATTRIBUTES:
        setattr(runtime, attribute, None)
    with open(work / TRANSCRIPTION_FILE, "wb") as fh:
        pickle.dump(runtime, fh, protocol=pickle.HIGHEST_PROTOCOL)
    meta = {"format": FORMAT, "key": key, "formulation": transcription.name,
            "solvers": list(solver_functions), "primary": primary,
            "casadi": ca.__version__, "compiler": _compiler_id(cc), "cflags": cflags(),
            "fallback_cflags": FALLBACK_CFLAGS,
            "compile_time_s": round(time.perf_counter() - t0, 1),
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    (work / META_FILE).write_text(json.dumps(meta, indent=1) + "\n")
    try:
        os.rename(work, final)
    except OSError:
        if not final.is_dir():
            raise
        # Another process stored the same NLP first: keep its entry.
    return final


def _run_jobs(commands):
    """Run compiler commands, one per core at a time; the first failure's output, or ""."""
    pending, running, failed = list(commands), [], ""
    while pending or running:
        while pending and len(running) < (os.cpu_count() or 1):
            cmd = pending.pop(0)
            running.append((cmd, subprocess.Popen(cmd, stdout=subprocess.PIPE,
                                                  stderr=subprocess.STDOUT, text=True)))
        done = [(cmd, proc) for cmd, proc in running if proc.poll() is not None]
        if not done:
            time.sleep(0.05)
            continue
        for cmd, proc in done:
            running.remove((cmd, proc))
            out, _ = proc.communicate()
            if proc.returncode != 0 and not failed:
                failed = f"{Path(cmd[-1]).name}: {out.strip()[-400:]}"
                pending.clear()
    return failed


def warn(message):
    """A line on stderr (the default progress of a compile)."""
    print(f"srb_jump_planner: {message}", file=sys.stderr, flush=True)
