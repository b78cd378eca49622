"""Bounded readers for the files a user hands in: robot, planner and sim YAML, plan JSON, MJCF.

A file is refused before it is parsed when it is larger than its limit: the size comes from
stat and at most limit + 1 bytes are read, so a huge file or /dev/zero never enters memory.
YAML and JSON are refused when they nest deeper than MAX_DEPTH, and YAML when its aliases
expand the document beyond MAX_YAML_NODES nodes: a "billion laughs" file composes in
microseconds as shared nodes, then explodes when a value is printed, copied or compared.

Limits (each one far above the shipped files):

    MAX_YAML_BYTES   1 MB       robot.yaml, planner.yaml, sim.yaml (the shipped ones < 11 KB)
    MAX_YAML_NODES   50 000     YAML nodes with every alias expanded (shipped ones < 1 000)
    MAX_DEPTH        50         nesting of YAML and JSON (robot.yaml nests 5 deep, plans 4)
    plan JSON        50 MB      plan.MAX_FILE_BYTES (the sim config's plan_gate.max_file_bytes
                                is the simulator's own, lower limit). 2000 knot times: 3.8 MB
                                with 8 contacts, 17.6 MB with 48; the joint trajectory adds
                                20.8 MB for 48 three-hinge legs (144 joints), 38.4 MB in all
                                (was 20 MB before plans carried joints)
    MAX_MJCF_BYTES   2 MB       each MJCF file, with its <include>s (a MuJoCo Menagerie
                                model is below 100 KB; meshes are separate files)
    MAX_MJCF_COPIES  1 000      <replicate> copies, flexcomp and composite points: a file of
                                a few hundred bytes can otherwise take minutes and gigabytes
    MAX_MJCF_CELLS   4 M        height field rows x columns, texture width x height

Every refusal is an InputFileError (a ConfigError, so a ValueError) whose message names the
file and the limit; no message formats the file's content.

The way out is here too: `shorten` cuts any text for a message, log or status field, and
`write_atomic` writes a file whole or not at all.
"""

import hashlib
import json
import os
import pickle
import re
import stat
import tempfile
from pathlib import Path

import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.resolver import Resolver

from .errors import ConfigError

MAX_YAML_BYTES = 1_000_000
MAX_YAML_NODES = 50_000
MAX_DEPTH = 50
MAX_MJCF_BYTES = 2_000_000
MAX_MJCF_FILES = 100          # the main file and its <include>s, transitively


class InputFileError(ConfigError):
    """An input file is missing, too large, too deep or not parseable; names file and limit."""

    def __init__(self, what, path, reason):
        """`what` is the kind of file (robot, planner config, ...); reason says what is wrong."""
        super().__init__(what, f"'{path}' {reason}")
        self.path = str(path)


def shorten(text, limit=80, one_line=False, count=True):
    """`text` cut to `limit` characters for a message, a log line or a status field.

    A longer text keeps its first limit - 3 characters and an ellipsis, followed (`count`) by
    its length: 'abc... (5000 characters)'; without `count` the result has at most `limit`
    characters. one_line: whitespace runs (newlines included) become single spaces first.
    Hostile input can make a text any length; every cut in the packages goes through here.
    """
    text = str(text)
    if one_line:
        text = " ".join(text.split())
    if len(text) <= limit:
        return text
    return text[:max(limit - 3, 0)] + "..." + (f" ({len(text)} characters)" if count else "")


def short(value, limit=80):
    """repr(value) cut to `limit` characters, for error messages about unbounded input.

    Containers are cut before they are formatted in full (a list of a million entries, or a
    structure built from aliases, would take minutes and gigabytes to repr whole).
    """
    if isinstance(value, (list, tuple, dict, set)):
        items = list(value.items() if isinstance(value, dict) else value)[:8]
        parts = []
        for item in items:
            parts.append(f"{short(item[0], limit)}: {short(item[1], limit)}"
                         if isinstance(value, dict) else short(item, limit))
            if sum(len(p) for p in parts) > limit:
                break
        ends = "{}" if isinstance(value, (dict, set)) else \
            ("()" if isinstance(value, tuple) else "[]")
        more = ", ..." if len(parts) < len(value) else ""
        text = ends[0] + ", ".join(parts) + more + ends[1]
    elif isinstance(value, str) and len(value) > limit:
        text = repr(value[:limit])
    else:
        text = repr(value)
    return shorten(text, limit, count=False)


def write_atomic(path, data, fsync=False):
    """Write `data` (str or bytes) to `path` through a temp file in its folder.

    The file is either its old content or the whole new one, never half written: the temp
    file is moved over `path` with os.replace (a symlink is replaced, not followed). fsync:
    flush the data to the disk before the move (a power cut keeps the old or the new file).
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb" if isinstance(data, bytes) else "w",
                       **({} if isinstance(data, bytes) else {"encoding": "utf-8"})) as fh:
            fh.write(data)
            if fsync:
                fh.flush()
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _size_text(n):
    return f"{n / 1e6:.1f} MB" if n >= 100_000 else f"{n} bytes"


def _limit_text(n):
    return f"{n / 1e6:g} MB" if n >= 100_000 else f"{n} bytes"


def read_bounded(path, limit, what):
    """The bytes of `path`, refused (InputFileError) when it holds more than `limit` bytes."""
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputFileError(what, path, "does not exist") from None
    except OSError as exc:
        raise InputFileError(what, path, f"cannot be read ({exc.strerror})") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputFileError(what, path, "is a folder, not a file")
    if st.st_size > limit:
        raise InputFileError(what, path, f"is {_size_text(st.st_size)}, above the limit of "
                             f"{_limit_text(limit)}")
    try:
        with open(path, "rb") as fh:
            # A device or pipe has no size: read one byte past the limit to tell.
            data = fh.read(limit + 1)
    except OSError as exc:
        raise InputFileError(what, path, f"cannot be read ({exc.strerror})") from None
    if len(data) > limit:
        raise InputFileError(what, path, f"holds more than the limit of {_limit_text(limit)}")
    return data


class _LimitExceeded(Exception):
    """Raised inside the composer; load_yaml turns it into an InputFileError."""


class _BoundedComposer(Composer):
    """PyYAML's composer that counts nodes as if every alias were expanded, and nesting.

    An alias costs the expanded size of the node it names, so a document whose aliases
    multiply its size is refused while it is composed, before anything is built from it.
    """

    def __init__(self, max_nodes, max_depth):
        super().__init__()
        self._max_nodes, self._max_depth = max_nodes, max_depth
        self._size = {}      # id(node) -> (expanded node count, expanded height)
        self._total = 0
        self._depth = 0

    def _count(self, n, mark):
        self._total += n
        if self._total > self._max_nodes:
            raise _LimitExceeded(f"expands to more than {self._max_nodes} nodes{_where(mark)} "
                                 "(an alias counts the nodes it repeats)")

    def _nest(self, height, mark):
        if self._depth + height > self._max_depth:
            raise _LimitExceeded(f"nests deeper than {self._max_depth} levels{_where(mark)}")

    def compose_node(self, parent, index):
        """One node, counted; an alias counts the expanded size of the node it repeats."""
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            target = self.anchors.get(event.anchor)
            if target is not None:
                if id(target) not in self._size:
                    raise _LimitExceeded(f"has an alias *{event.anchor[:40]} inside the node "
                                         f"it names{_where(event.start_mark)}")
                count, height = self._size[id(target)]
                self._count(count, event.start_mark)
                self._nest(height, event.start_mark)
            return super().compose_node(parent, index)
        self._nest(1, event.start_mark)
        self._count(1, event.start_mark)
        self._depth += 1
        node = super().compose_node(parent, index)
        self._depth -= 1
        if isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        elif isinstance(node, yaml.SequenceNode):
            children = node.value
        else:
            children = ()
        sizes = [self._size[id(c)] for c in children]
        self._size[id(node)] = (1 + sum(s[0] for s in sizes),
                                1 + max((s[1] for s in sizes), default=0))
        return node


def _where(mark):
    return f" at line {mark.line + 1}" if mark is not None else ""


# libyaml scans and parses when it is installed (fast on long scalars); the counting composer
# and the safe constructor are PyYAML's Python classes either way.
try:
    from yaml._yaml import CParser as _Parser

    class _BoundedLoader(_BoundedComposer, _Parser, SafeConstructor, Resolver):
        def __init__(self, data, max_nodes, max_depth):
            _Parser.__init__(self, data)
            _BoundedComposer.__init__(self, max_nodes, max_depth)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)
except ImportError:  # PyYAML without libyaml
    from yaml.parser import Parser
    from yaml.reader import Reader
    from yaml.scanner import Scanner

    class _BoundedLoader(_BoundedComposer, Reader, Scanner, Parser, SafeConstructor, Resolver):
        def __init__(self, data, max_nodes, max_depth):
            Reader.__init__(self, data)
            Scanner.__init__(self)
            Parser.__init__(self)
            _BoundedComposer.__init__(self, max_nodes, max_depth)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)


def parse_yaml(data, what, path, max_nodes=MAX_YAML_NODES, max_depth=MAX_DEPTH):
    """The value of one YAML document (bytes or str) with the node and depth limits."""
    loader = _BoundedLoader(data, max_nodes, max_depth)
    try:
        return loader.get_single_data()
    except _LimitExceeded as exc:
        raise InputFileError(what, path, str(exc)) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = str(getattr(exc, "problem", None) or getattr(exc, "reason", None) or "")
        if "nesting depth" in problem:  # libyaml's own cap (1000) came before ours
            raise InputFileError(what, path, f"nests deeper than {max_depth} levels"
                                 f"{_where(mark)}") from None
        text = ": ".join(t for t in (str(getattr(exc, "context", None) or ""), problem) if t)
        raise InputFileError(what, path, f"is not valid YAML{_where(mark)} "
                             f"({(text or type(exc).__name__)[:120]})") from None
    except RecursionError:
        raise InputFileError(what, path, f"nests deeper than {max_depth} levels") from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise InputFileError(what, path, f"has a value that cannot be read "
                             f"({str(exc).split(':')[0][:120]})") from None
    finally:
        loader.dispose()


def load_yaml(path, what, max_bytes=MAX_YAML_BYTES):
    """The parsed YAML file `path`, refused (InputFileError) beyond the limits above.

    A file whose bytes were parsed before in this process is not parsed again: a sweep
    builds a simulator per case, and parsing its robot and config files was most of that.
    Each call gets its own copy.
    """
    data = read_bounded(path, max_bytes, what)
    digest = hashlib.sha1(data if isinstance(data, bytes) else data.encode()).digest()
    frozen = _PARSED.pop(digest, None)
    if frozen is None:
        frozen = pickle.dumps(parse_yaml(data, what, path), protocol=pickle.HIGHEST_PROTOCOL)
    _PARSED[digest] = frozen          # most recently used last
    while len(_PARSED) > _PARSED_MAX:
        del _PARSED[next(iter(_PARSED))]
    return pickle.loads(frozen)


_PARSED = {}        # sha1 of a file's bytes -> its parsed value, pickled
_PARSED_MAX = 64


def json_depth_ok(value, max_depth=MAX_DEPTH):
    """Whether lists and dicts in `value` nest at most `max_depth` levels (no recursion)."""
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if depth > max_depth:
            return False
        children = item.values() if isinstance(item, dict) else item
        stack.extend((c, depth + 1) for c in children if isinstance(c, (list, dict)))
    return True


def load_json(path, what, max_bytes, max_depth=MAX_DEPTH):
    """The parsed JSON file `path`, refused beyond `max_bytes` or `max_depth` levels."""
    data = read_bounded(path, max_bytes, what)
    try:
        value = json.loads(data)
    except RecursionError:
        raise InputFileError(what, path, f"nests deeper than {max_depth} levels") from None
    except ValueError as exc:  # bad JSON, bad UTF-8, an integer of too many digits
        raise InputFileError(what, path, f"is not valid JSON ({str(exc)[:120]})") from None
    if isinstance(value, (list, dict)) and not json_depth_ok(value, max_depth):
        raise InputFileError(what, path, f"nests deeper than {max_depth} levels")
    return value


# MJCF elements whose numbers multiply a small file into a large model: nested <replicate>
# counts (three levels of 100 make a million geoms: 30 s and 8 GB), flexcomp and composite
# grids (8000 points take 5 s to compile), height fields and textures (8000 x 8000 is 1 GB).
MAX_MJCF_COPIES = 1_000       # <replicate> copies (nesting multiplies), flexcomp/composite points
MAX_MJCF_CELLS = 1 << 22      # hfield nrow x ncol and texture width x height (4 M)

_COMMENT = re.compile(rb"<!--.*?-->", re.S)
_TAG = re.compile(rb"<(/?)([A-Za-z_][\w.:-]*)((?:[^>\"']|\"[^\"]*\"|'[^']*')*)>", re.S)
_ATTR = re.compile(rb"([\w.:-]+)\s*=\s*(\"[^\"]*\"|'[^']*')")


def _numbers(attrs, name):
    """The numbers of attribute `name` of a tag ([] when absent or not numbers)."""
    for key, value in _ATTR.findall(attrs):
        if key == name:
            try:
                return [int(float(v)) for v in value[1:-1].split()]
            except (ValueError, OverflowError):
                return []  # MuJoCo refuses it with its own message
    return []


def _product(values):
    out = 1
    for v in values:
        out *= max(int(v), 1)
    return out


def _mjcf_size_check(data, path, what):
    """Refuse elements that expand a small MJCF into a huge model (see MAX_MJCF_COPIES)."""
    copies, stack = 0, []     # stack: copies of the enclosing <replicate> elements
    for closing, name, attrs in _TAG.findall(_COMMENT.sub(b"", data)):
        times = stack[-1] if stack else 1
        tag = name.decode("ascii", "replace")
        if name == b"replicate":
            if closing:
                if stack:
                    stack.pop()
                continue
            factor = times * _product(_numbers(attrs, b"count") or [1])
            copies += factor
            if copies > MAX_MJCF_COPIES:
                raise InputFileError(what, path, f"makes more than {MAX_MJCF_COPIES} copies "
                                     "with <replicate> (nested counts multiply)")
            if not attrs.rstrip().endswith(b"/"):
                stack.append(factor)
        elif closing:
            continue
        elif name in (b"flexcomp", b"composite"):
            if times * _product(_numbers(attrs, b"count")) > MAX_MJCF_COPIES:
                raise InputFileError(what, path, f"has a <{tag}> of more than "
                                     f"{MAX_MJCF_COPIES} points")
        elif name in (b"hfield", b"texture"):
            keys = (b"nrow", b"ncol") if name == b"hfield" else (b"width", b"height")
            cells = _product(sum((_numbers(attrs, k) for k in keys), []))
            if cells > MAX_MJCF_CELLS:
                raise InputFileError(what, path, f"has a <{tag}> of {cells} cells, above the "
                                     f"limit of {MAX_MJCF_CELLS}")


_INCLUDE = re.compile(rb"<include\b[^>]*?\bfile\s*=\s*(\"[^\"]*\"|'[^']*')", re.S)


def check_mjcf(path, what="model", max_bytes=MAX_MJCF_BYTES, max_files=MAX_MJCF_FILES):
    """Refuse an MJCF file and its <include>s: above `max_bytes` each, or expanding too far.

    Expanding: elements that would make a huge model (MAX_MJCF_COPIES, MAX_MJCF_CELLS).
    MuJoCo reads the files itself; this reads each at most once, bounded, to find the
    includes (relative to the including file's folder, as MuJoCo resolves them).
    """
    todo, seen = [Path(path)], set()
    while todo:
        current = todo.pop()
        key = os.path.realpath(current)
        if key in seen:
            continue
        seen.add(key)
        if len(seen) > max_files:
            raise InputFileError(what, path, f"includes more than {max_files} files")
        data = read_bounded(current, max_bytes, what)
        _mjcf_size_check(data, current, what)
        for match in _INCLUDE.finditer(data):
            name = os.fsdecode(match.group(1)[1:-1])
            todo.append(Path(name) if os.path.isabs(name) else current.parent / name)
