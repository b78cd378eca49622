"""BLAS threads: small dense problems run on one.

NumPy's and SciPy's OpenBLAS split even a 40 x 40 problem over threads; on a machine whose
cores are busy the threads wait on each other, and the wheel balance's LQR (a discrete Riccati
equation of about 40 states) took 25-30 ms instead of 7. `single_threaded()` holds both
libraries to one thread for the calling thread while a block runs
(`openblas_set_num_threads_local`; nothing happens where that is not found).
"""

import contextlib
import ctypes
import glob
import importlib
import os

_SETTERS = None


def _setters():
    global _SETTERS
    if _SETTERS is None:
        _SETTERS = []
        for package in ("numpy", "scipy"):
            try:
                folder = os.path.dirname(importlib.import_module(package).__file__) + ".libs"
            except ImportError:
                continue
            for path in sorted(glob.glob(os.path.join(folder, "*openblas*.so*"))):
                try:
                    fn = ctypes.CDLL(path).openblas_set_num_threads_local
                except (OSError, AttributeError):
                    continue
                fn.argtypes, fn.restype = [ctypes.c_int], ctypes.c_int
                _SETTERS.append(fn)
    return _SETTERS


@contextlib.contextmanager
def single_threaded():
    """BLAS on one thread (this thread's calls) while the block runs."""
    setters = _setters()
    before = [fn(1) for fn in setters]
    try:
        yield
    finally:
        for fn, n in zip(setters, before):
            fn(n)
