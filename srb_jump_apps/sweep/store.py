"""The output folder of a sweep: its definition, the rows as they come, the final table.

    sweep.json      {"format": "srb_jump_sweep/1", definition, digests, n_cases, created}
    rows.jsonl      one JSON object per finished case, appended and flushed (and fsynced) as
                    the case finishes; the file is the sweep's state
    results.parquet (or results.csv) the table of the sweep's rows in case order, at the end

Crash safety: a row is written with a single write of one complete line while SIGINT and
SIGTERM are held back, then flushed and fsynced. A process killed in the middle of a write
leaves at most one partial last line; reading skips it (and truncates it away before the next
append), so --resume runs that case again. A case id already in the file is never appended
a second time.
"""

import json
import math
import os
import signal
import time
from contextlib import contextmanager
from pathlib import Path

from srb_jump_planner.safe_io import write_atomic

FORMAT = "srb_jump_sweep/1"
MANIFEST = "sweep.json"
ROWS = "rows.jsonl"


class StoreError(ValueError):
    """The output folder cannot take this sweep; the message says why and what to do."""


class ResultStore:
    """Rows of one sweep in `folder`; `open()` first, then `append(row)` per finished case."""

    def __init__(self, folder):
        """A store in `folder` (created by open())."""
        self.folder = Path(folder)
        self.rows_path = self.folder / ROWS
        self.manifest_path = self.folder / MANIFEST
        self._fh = None
        self.ids = set()
        self.skipped_lines = 0

    def open(self, manifest, resume):
        """Create or resume the sweep; returns the rows already there (dict by case id).

        manifest: {"definition": ..., "digests": ..., "n_cases": ...}. Without `resume` the
        folder must hold no sweep; with it, a sweep there must have the same definition and
        digests (or the folder is new).
        """
        if self.folder.exists() and not self.folder.is_dir():
            raise StoreError(f"--out: {self.folder} is not a folder")
        has_sweep = self.manifest_path.exists() or self.rows_path.exists()
        if has_sweep and not resume:
            raise StoreError(f"--out: {self.folder} holds a sweep already; add --resume to "
                             "finish it, or choose another folder")
        existing = {}
        if has_sweep:
            old = self.read_manifest()
            for key in ("definition", "digests"):
                if old.get(key) != manifest[key]:
                    diff = _differences(old.get(key) or {}, manifest[key])
                    raise StoreError(f"--resume: the sweep in {self.folder} was run with other "
                                     f"settings ({key}: {diff}); resume it with the same "
                                     "options and configs, or choose another folder")
            existing = self._read_rows(repair=True)
        else:
            try:
                self.folder.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise StoreError(f"--out: cannot create {self.folder}: "
                                 f"{exc.strerror or exc}") from None
            doc = {"format": FORMAT, **manifest,
                   "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
            try:
                write_atomic(self.manifest_path, json.dumps(doc, indent=1) + "\n")
            except OSError as exc:
                raise StoreError(f"--out: cannot write {self.manifest_path}: "
                                 f"{exc.strerror or exc}") from None
        self.ids = set(existing)
        try:
            self._fh = open(self.rows_path, "a", encoding="utf-8")
        except OSError as exc:
            raise StoreError(f"--out: cannot write {self.rows_path}: {exc.strerror or exc}") \
                from None
        return existing

    def read_manifest(self):
        """The sweep.json of the folder ({} if there is none)."""
        try:
            with open(self.manifest_path, encoding="utf-8") as fh:
                doc = json.load(fh)
        except FileNotFoundError:
            return {}
        except (OSError, ValueError) as exc:
            raise StoreError(f"--out: {self.manifest_path} is unreadable: {exc}") from None
        if doc.get("format") != FORMAT:
            raise StoreError(f"--out: {self.manifest_path} is not a sweep ({FORMAT})")
        return doc

    def append(self, row):
        """Write one finished case; a case id already stored is not written again."""
        if row["case_id"] in self.ids:
            return False
        line = json.dumps(_finite(row), allow_nan=False, default=_json_default) + "\n"
        with _signals_held():
            self._fh.write(line)
            self._fh.flush()
            os.fsync(self._fh.fileno())
        self.ids.add(row["case_id"])
        return True

    def close(self):
        """Close the rows file."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def rows(self):
        """Every complete row of the file, by case id (the first of an id wins)."""
        return self._read_rows(repair=False)

    def _read_rows(self, repair):
        rows = {}
        self.skipped_lines = 0
        if not self.rows_path.exists():
            return rows
        data = self.rows_path.read_bytes()
        pos = 0
        while pos < len(data):
            end = data.find(b"\n", pos)
            if end < 0:
                break  # a partial last line: the case was cut short and runs again
            try:
                row = json.loads(data[pos:end])
                rows.setdefault(row["case_id"], row)
            except (ValueError, KeyError, TypeError):
                self.skipped_lines += 1
            pos = end + 1
        if repair and data and not data.endswith(b"\n"):
            # Cut the partial last line off, so the next row starts on a line of its own.
            with open(self.rows_path, "r+b") as fh:
                fh.truncate(data.rfind(b"\n") + 1)
        return rows


def write_table(rows, folder, kind="parquet"):
    """The rows as results.parquet (pyarrow) or results.csv; returns the path written."""
    folder = Path(folder)
    if kind == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        path = folder / "results.parquet"
        columns = _columns(rows)
        # Column by column over every row: a row without a field (a case that was not
        # simulated has no result fields) is a null there.
        try:
            table = pa.table({k: [r.get(k) for r in rows] for k in columns})
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            # Columns whose rows mix kinds (a list here, a number there) go in as JSON text.
            flat = [_flat(r, json_nested=True) for r in rows]
            table = pa.table({k: [r.get(k) for r in flat] for k in columns})
        table = _typed_nulls(table, pa)
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink)
        write_atomic(path, sink.getvalue().to_pybytes())
        return path
    import csv
    import io

    path = folder / "results.csv"
    columns = _columns(rows)
    buf = io.StringIO()
    out = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore")
    out.writeheader()
    for row in rows:
        out.writerow(_flat(row, json_nested=True))
    write_atomic(path, buf.getvalue())
    return path


# Columns that may be all null in a sweep (no failure, no fallback, ...) and their type then,
# so that every table of the format has the same schema; other null columns become float64.
_STRING_COLUMNS = {"plan_status", "plan_error", "plan_id", "solver", "fallback_from",
                   "solver_status", "sim_status", "sim_error", "fall_reason", "failure",
                   "reproduce", "perturb_text", "result_format", "final_mode", "robot"}
_LIST_COLUMNS = {"failed": "string", "planned_landing": "float64",
                 "achieved_landing": "float64"}


def _typed_nulls(table, pa):
    for i, fld in enumerate(table.schema):
        if not pa.types.is_null(fld.type):
            continue
        if fld.name in _STRING_COLUMNS:
            kind = pa.string()
        elif fld.name in _LIST_COLUMNS:
            kind = pa.list_(getattr(pa, _LIST_COLUMNS[fld.name])())
        else:
            kind = pa.float64()
        table = table.set_column(i, pa.field(fld.name, kind),
                                 pa.nulls(table.num_rows, type=kind))
    return table


def _columns(rows):
    """Every field of any row, in the order they first appear."""
    seen = {}
    for row in rows:
        for key in row:
            seen.setdefault(key, None)
    return list(seen)


def _flat(row, json_nested):
    return {k: (json.dumps(v) if json_nested and isinstance(v, (list, dict)) else v)
            for k, v in row.items()}


def _finite(value):
    """NaN and infinities as None (JSON has no such numbers), in nested values too."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def _json_default(value):
    """Plain numbers for numpy scalars in rows."""
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def _differences(old, new):
    keys = sorted(set(old) | set(new))
    diff = [f"{k} {old.get(k)!r} then, {new.get(k)!r} now" for k in keys
            if old.get(k) != new.get(k)]
    text = "; ".join(diff)
    return text if len(text) <= 300 else text[:299] + "…"


@contextmanager
def _signals_held():
    """Hold SIGINT and SIGTERM back while a row is written (main thread; elsewhere a no-op)."""
    held = {signal.SIGINT, signal.SIGTERM}
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    except (AttributeError, ValueError, OSError):
        old = None
    try:
        yield
    finally:
        if old is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
