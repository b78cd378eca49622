"""Locate the package's data folders (config, models) in a source tree or an install."""

import os
import sys
from pathlib import Path

_PACKAGE = "srb_jump_planner"


def _candidates(kind):
    env = os.environ.get("SRB_JUMP_SHARE_DIR")
    if env:
        yield Path(env) / kind
    # Source tree / editable install: the folder sits next to the python packages.
    yield Path(__file__).resolve().parents[1] / kind
    # colcon / pip install: data_files land in <prefix>/share/<package>/.
    yield Path(sys.prefix) / "share" / _PACKAGE / kind
    here = Path(__file__).resolve()
    for parent in here.parents:
        share = parent / "share" / _PACKAGE / kind
        if share.is_dir():
            yield share


def data_dir(kind):
    """Return the folder `kind` ('config', 'models', ...) of the installed package."""
    for path in _candidates(kind):
        if path.is_dir():
            return path
    raise FileNotFoundError(
        f"cannot find the '{kind}' folder of {_PACKAGE}; set SRB_JUMP_SHARE_DIR to the folder "
        f"that contains it")


def config_path(*parts):
    """Path of a file under config/."""
    return data_dir("config").joinpath(*parts)


ROBOT_FILE = "robot.yaml"


def known_robots():
    """Names of the robots shipped under config/robots/ (folders with a robot.yaml)."""
    return sorted(p.parent.name for p in config_path("robots").glob(f"*/{ROBOT_FILE}"))


def robot_path(name_or_path):
    """The robot.yaml of a robot given by name (config/robots/NAME/), folder or YAML path."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml"):
        if not candidate.is_file():
            raise FileNotFoundError(f"robot: no such file '{name_or_path}'")
        return candidate
    if candidate.is_dir():
        if not (candidate / ROBOT_FILE).is_file():
            raise FileNotFoundError(f"robot: folder '{name_or_path}' has no {ROBOT_FILE}")
        return candidate / ROBOT_FILE
    path = config_path("robots", str(name_or_path), ROBOT_FILE)
    if "/" in str(name_or_path) or not path.is_file():
        raise FileNotFoundError(
            f"robot: unknown robot '{name_or_path}' (known: {', '.join(known_robots())}; or "
            f"give a robot folder or a robot.yaml path)")
    return path
