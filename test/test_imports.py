"""The floors of the package: which module may import which, and what each imports without.

Bottom to top: the planner core (srb_jump_planner: no ROS, no MuJoCo at import), the simulation
(sim_bridge: no ROS), the applications (srb_jump_apps: the srb-jump command line, sweeps,
libraries; no ROS) and the ROS layer (srb_jump_ros). No import runs back up a floor, and no
module imports itself around a circle; imports inside functions count too.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

FLOORS = ("srb_jump_planner", "sim_bridge", "srb_jump_apps", "srb_jump_ros")

BLOCKER = """
import importlib.abc, sys
blocked = sys.argv[2].split(',')
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        top = name.split('.')[0]
        if 'ros' in blocked and (top in ('rclpy', 'rosidl_runtime_py')
                                 or top.endswith(('_msgs', '_srvs'))):
            raise ImportError('ROS module blocked: ' + name)
        if 'mujoco' in blocked and top == 'mujoco':
            raise ImportError('MuJoCo blocked: ' + name)
        return None
sys.meta_path.insert(0, Block())
import importlib, traceback
MARK = '@@ import failed: '
failed = []
for module in sys.argv[1].split(','):
    try:
        importlib.import_module(module)
    except Exception:
        failed.append(MARK + module + ': ' + traceback.format_exc(limit=-3))
sys.exit(''.join(failed) or None)
"""


def modules(package):
    """Dotted names of every module of `package` (a folder at the top of the checkout)."""
    names = []
    for path in sorted((ROOT / package).rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def imports_of(module):
    """First-party modules `module` imports anywhere in its source (functions included)."""
    path = ROOT / Path(*module.split("."))
    path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
    tree = ast.parse(path.read_text(), str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(parent + ([base] if base else []))
            names = [base] + [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        found.update(n for n in names if n.split(".")[0] in FLOORS)
    known = set(ALL)
    # `from pkg import name` names a module only when pkg.name is one.
    return {n for n in found if n in known} - {module}


REPORT_MARK = "@@ import failed: "  # as in BLOCKER

ALL = [m for package in FLOORS for m in modules(package)]


def floor(module):
    return FLOORS.index(module.split(".")[0])


def test_every_floor_has_modules():
    for package in FLOORS:
        assert len(modules(package)) > 1, package


@pytest.mark.parametrize("module", ALL)
def test_no_import_runs_up_a_floor(module):
    up = sorted(m for m in imports_of(module) if floor(m) > floor(module))
    assert not up, f"{module} ({FLOORS[floor(module)]}) imports from a floor above: {up}"


def test_no_import_circles():
    graph = {m: imports_of(m) for m in ALL}
    # A module imports its package's __init__ implicitly; leave those edges out.
    circles, index, low, stack, on_stack = [], {}, {}, [], set()

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for v in ALL:
        if v not in index:
            visit(v)
    assert not circles, f"modules that import each other around a circle: {circles}"


@pytest.fixture(scope="module")
def import_failures():
    """Per module below the ROS floor: its import failure, or "" when it imports.

    ROS is blocked (MuJoCo too for the core). One interpreter per floor imports every module in
    turn: a blocked import fails the module that makes it, whichever module ran first.
    """
    failures = {}
    for package in FLOORS[:-1]:
        blocked = "ros,mujoco" if package == FLOORS[0] else "ros"
        names = modules(package)
        result = subprocess.run([sys.executable, "-c", BLOCKER, ",".join(names), blocked],
                                capture_output=True, text=True, cwd=ROOT, timeout=300)
        failures.update(dict.fromkeys(names, ""))
        for block in result.stderr.split(REPORT_MARK)[1:]:
            name, _, text = block.partition(": ")
            failures[name] = text or "failed"
        if result.returncode and not any(failures[n] for n in names):
            failures.update(dict.fromkeys(names, result.stderr[-2000:]))
    return failures


@pytest.mark.parametrize("module", [m for m in ALL if floor(m) < FLOORS.index("srb_jump_ros")])
def test_imports_without_ros(module, import_failures):
    assert not import_failures[module], import_failures[module][-2000:]


def test_blocker_really_blocks():
    for module, blocked, words in (("rclpy", "ros", "ROS module blocked: rclpy"),
                                   ("mujoco", "mujoco", "MuJoCo blocked: mujoco")):
        result = subprocess.run([sys.executable, "-c", BLOCKER, module, blocked],
                                capture_output=True, text=True, cwd=ROOT)
        assert result.returncode != 0 and words in result.stderr


def test_the_import_graph_sees_lazy_and_relative_imports():
    assert "srb_jump_planner.errors" in imports_of("srb_jump_planner._validate")  # relative
    assert "srb_jump_apps.plan_cli" not in imports_of("srb_jump_apps.cli")  # entry points
    assert "srb_jump_planner.planner" in imports_of("srb_jump_apps.plan_cli")  # in a function
