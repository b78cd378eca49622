#!/usr/bin/env bash
# Move the test files into one folder per group: test/unit, test/sim, test/ros (the groups of
# GROUPS in test/conftest.py, which marks the tests by their folder from then on). The helpers
# (conftest.py, ros_helpers.py, ros_peer.py, bag_publisher.py, reference_plan.py,
# test_planner_support.py), golden/ and c/ stay in test/. Besides the moves (git mv; plain mv
# for a file git does not track), it
#   - rewrites paths relative to a moved file's own folder (the files take ROOT and TEST_DIR
#     from conftest; this is for a use that came back);
#   - gives the module fixtures of test_bag.py and test_bag_crash.py conftest's module-scoped
#     ROS domain instead of one derived from the pid (another worker's, under pytest-xdist);
#   - rewrites test/test_X.py to test/<group>/test_X.py in the repository's text files
#     (README.md, .ci/run, bench/, docstrings) and lets bench/record_crash_bench.py import
#     test_bag_crash from test/ros;
#   - checks that each group collects as many tests as before the move, and ruff.
# Nothing is staged but the moves, nothing is committed: review with `git status`, `git diff`.
# A second run moves nothing more.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PY=.venv/bin/python

unit=(
  test_envelope_tool test_imports test_input_limits test_kernel test_library test_lint
  test_msg_convert test_pacing test_planner_cache test_planner_cli test_planner_constraints
  test_planner_dynamics test_planner_export test_planner_formulations test_planner_golden
  test_planner_rolling test_planner_spec test_robot_config test_service
)
sim=(
  test_custom_robot test_outputs test_plan_gate test_quadruped test_sim_balance test_sim_cli
  test_sim_jump test_sim_model test_sweep test_sweep_orphans
)
ros=(
  test_bag test_bag_crash test_cdr_fuzz test_e2e test_node_params test_planner_node
  test_readme_client test_ros2_cli test_ros_roundtrip test_service_load test_teleop
)

members() {  # members GROUP: the file names of the group
  case $1 in unit) echo "${unit[@]}" ;; sim) echo "${sim[@]}" ;; ros) echo "${ros[@]}" ;; esac
}
count() {  # count GROUP: how many tests pytest selects with the group's marker
  "$PY" -m pytest -q --collect-only -p no:cacheprovider -m "$1" test 2>/dev/null \
    | sed -n -E 's#^([0-9]+)(/[0-9]+)? tests? collected.*#\1#p'
}

# This script's lists and GROUPS of test/conftest.py agree and name every test file.
"$PY" - "$(members unit)" "$(members sim)" "$(members ros)" <<'EOF'
import sys
from pathlib import Path

sys.path.insert(0, "test")
import conftest

listed = dict(zip(("unit", "sim", "ros"), map(str.split, sys.argv[1:])))
mine = {name: group for group, names in listed.items() for name in names}
if mine != conftest.GROUPS:
    sys.exit("tools/arrange_tests.sh and GROUPS in test/conftest.py differ: "
             f"{sorted(set(mine.items()) ^ set(conftest.GROUPS.items()))}")
files = {p.stem for p in Path("test").rglob("test_*.py")} - {"test_planner_support"}
if files - set(mine):
    sys.exit(f"test files in no group: {sorted(files - set(mine))}; add them to both lists")
EOF

declare -A before
for group in unit sim ros; do before[$group]=$(count "$group"); done

moved=()
for group in unit sim ros; do
  mkdir -p "test/$group"
  for name in $(members "$group"); do
    src="test/$name.py" dst="test/$group/$name.py"
    [[ -f "$dst" ]] && continue
    if [[ ! -f "$src" ]]; then echo "note: $src does not exist"; continue; fi
    if git ls-files --error-unmatch "$src" >/dev/null 2>&1; then
      git mv "$src" "$dst"
    else
      mv "$src" "$dst"
      echo "note: $src is not tracked by git; moved with mv"
    fi
    moved+=("$dst")
  done
done

# test/ is one level up now. In this order: ROOT (parents[1]) first, then what becomes parents[1].
for dst in "${moved[@]}"; do
  sed -i -E \
    -e 's#Path\(__file__\)\.resolve\(\)\.parents\[1\]#Path(__file__).resolve().parents[2]#g' \
    -e 's#Path\(__file__\)\.with_name\(("[^"]*")\)#Path(__file__).parents[1] / \1#g' \
    -e 's#Path\(__file__\)\.resolve\(\)\.parent / #Path(__file__).resolve().parents[1] / #g' \
    "$dst"
done

# The module fixtures that pick a ROS domain from the pid take one from conftest's pool.
"$PY" - <<'EOF'
from pathlib import Path

for name, fixture, old, new in (
        ("test_bag", "recorded", "domain = 1 + (os.getpid() * 11 + 57) % 100",
         "domain = ros_domain_module"),
        ("test_bag_crash", "session", "env = ros_env(1 + (os.getpid() * 11 + 71) % 100)",
         "env = ros_env(ros_domain_module)")):
    path = Path(f"test/ros/{name}.py")
    text = path.read_text()
    head = f"def {fixture}(tmp_path_factory):"
    if old in text and head in text:
        path.write_text(text.replace(old, new).replace(
            head, f"def {fixture}(tmp_path_factory, ros_domain_module):"))
    elif "ros_domain_module" not in text:
        print(f"warning: {path}: let the fixture {fixture} take ros_domain_module (conftest)")
EOF

# References to the moved files elsewhere.
for group in unit sim ros; do
  for name in $(members "$group"); do
    for file in $(git grep --untracked -IlF "test/$name.py" || true); do
      sed -i "s#\btest/$name\.py#test/$group/$name.py#g" "$file"
    done
  done
done
sed -i 's#^sys\.path\.insert(0, str(ROOT / "test"))$#sys.path[:0] = [str(ROOT / "test"), str(ROOT / "test" / "ros")]#' \
  bench/record_crash_bench.py

# Checks: as many tests in every group, no path relative to a moved file's folder, lint.
status=0
for group in unit sim ros; do
  after=$(count "$group")
  if [[ "$after" != "${before[$group]}" ]]; then
    echo "error: -m $group selects $after tests, ${before[$group]} before the move"; status=1
  fi
done
if grep -nE '__file__\)\.(with_name|parent\b|resolve\(\)\.parent\b)' test/{unit,sim,ros}/*.py; then
  echo "error: these uses of __file__ point at the moved file's own folder"; status=1
fi
.venv/bin/ruff check --no-cache test bench || status=1
if ((status == 0)); then
  echo "moved; -m unit: ${before[unit]}, -m sim: ${before[sim]}, -m ros: ${before[ros]} tests"
fi
exit $status
