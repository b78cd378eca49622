#!/usr/bin/env bash
# Create .venv with ROS 2 Jazzy from PyPI wheels, build srb_jump_msgs into the venv's prefix and
# install this package in editable mode. Idempotent: a step whose inputs did not change is skipped.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
PY="${PYTHON:-python3.11}"
STAMPS="$VENV/.stamps"
log() { printf '[setup] %s\n' "$*"; }

digest() { cat "$@" | sha256sum | cut -c1-16; }
fresh() { [[ -f "$STAMPS/$1" && "$(cat "$STAMPS/$1")" == "$2" ]]; }
stamp() { mkdir -p "$STAMPS"; echo "$2" > "$STAMPS/$1"; }

# 1. System packages: Mesa EGL for offscreen CPU rendering, ffmpeg for videos. Only when missing.
need_apt=()
for pkg in libegl1 libegl-mesa0 libgl1-mesa-dri ffmpeg; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need_apt+=("$pkg")
done
if ((${#need_apt[@]})); then
  if [[ $(id -u) -eq 0 ]] && command -v apt-get >/dev/null; then
    log "installing Debian packages: ${need_apt[*]}"
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need_apt[@]}" >/dev/null
  else
    log "warning: missing Debian packages ${need_apt[*]} (video rendering needs them)"
  fi
fi

# 2. The virtual environment and pinned wheels.
if [[ ! -x "$VENV/bin/python" ]]; then
  log "creating $VENV with $PY"
  "$PY" -m venv "$VENV"
fi
req_digest="$(digest "$ROOT/requirements.txt" "$ROOT/requirements-build.txt")"
if ! fresh wheels "$req_digest"; then
  log "installing pinned wheels (ROS 2 Jazzy, casadi, mujoco, osqp, ...)"
  "$VENV/bin/pip" install -q -r "$ROOT/requirements.txt" -r "$ROOT/requirements-build.txt"
  stamp wheels "$req_digest"
  rm -f "$STAMPS/msgs"
fi

# 3. The wheels' exported CMake targets name the wheel build machine's Python and numpy
#    include folders; point them at this venv's.
py_include="$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
np_include="$("$VENV/bin/python" -c 'import numpy; print(numpy.get_include())')"
mapfile -t stale < <(grep -rl --include='*.cmake' '/opt/python/cp311-cp311' "$VENV/share" 2>/dev/null || true)
if ((${#stale[@]})); then
  log "fixing ${#stale[@]} exported CMake files that point at /opt/python/cp311-cp311"
  sed -i \
    -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#${np_include}#g" \
    -e "s#/opt/python/cp311-cp311/include/python3.11#${py_include}#g" \
    "${stale[@]}"
fi

# 4. The interface package, built with CMake and installed into the venv's prefix.
msgs_digest="$(digest "$ROOT"/msg_defs/CMakeLists.txt "$ROOT"/msg_defs/package.xml \
  "$ROOT"/msg_defs/msg/*.msg "$ROOT"/msg_defs/srv/*.srv)"
if ! fresh msgs "$msgs_digest" || ! "$VENV/bin/python" -c 'import srb_jump_msgs.srv' 2>/dev/null; then
  log "building srb_jump_msgs"
  # Inside the venv: a colcon build of this tree uses build/ for its own packages.
  build="$VENV/build/srb_jump_msgs"
  rm -rf "$build"; mkdir -p "$build"
  (
    export PATH="$VENV/bin:$PATH" AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV"
    cmake -S "$ROOT/msg_defs" -B "$build" -DCMAKE_INSTALL_PREFIX="$VENV" \
      -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release \
      >"$build/configure.log" 2>&1 || { cat "$build/configure.log"; exit 1; }
    cmake --build "$build" -j"$(nproc)" >"$build/build.log" 2>&1 || { tail -50 "$build/build.log"; exit 1; }
    cmake --install "$build" >"$build/install.log" 2>&1 || { tail -50 "$build/install.log"; exit 1; }
  )
  stamp msgs "$msgs_digest"
fi

# 5. This package, editable. setup.cfg sends its scripts to lib/srb_jump_planner (where
#    `ros2 run` looks); link them into bin/ as well.
if [[ ! -f "$VENV/lib/python3.11/site-packages/srb-jump-planner.egg-link" ]] \
   || [[ "$ROOT/setup.py" -nt "$STAMPS/package" ]]; then
  log "installing srb_jump_planner (editable)"
  "$VENV/bin/pip" install -q --no-deps --no-build-isolation -e "$ROOT"
  mkdir -p "$STAMPS"; touch "$STAMPS/package"
fi
for script in "$VENV"/lib/srb_jump_planner/*; do
  ln -sf "$script" "$VENV/bin/$(basename "$script")"
done

"$VENV/bin/python" -c 'import rclpy, srb_jump_planner, sim_bridge; from srb_jump_msgs.srv import PlanJump; from srb_jump_msgs.msg import JumpTrajectory, JumpResult, SimStatus' \
  || { log "error: the environment does not import"; exit 1; }
log "ready: $VENV"
