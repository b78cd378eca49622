"""The compiled NLP (srb_jump_planner.compiled_nlp): the interpreted NLP's plans, cached.

Loaded from its cache without a build, and every way the cache can miss or fail.

The NLPs here are coarse (a few knots per phase) and compiled at -O0, so that a compile takes
seconds; the default NLP's compile and its speed are in bench/compiled_bench.py. Without a
C compiler the tests that compile are skipped: the interpreted path is what every other test
runs (test/conftest.py sets SRB_JUMP_COMPILED_NLP=off).
"""

import pickle
import shutil

import numpy as np
import pytest

from srb_jump_planner import compiled_nlp
from srb_jump_planner.planner import JumpPlanner
from srb_jump_planner.planner_config import load_planner_config
from srb_jump_planner.reference import make_schedule, reference_motion
from srb_jump_planner.robot import load_robot
from srb_jump_planner.transcription import InitialState

KNOTS = (4, 3, 4)
needs_cc = pytest.mark.skipif(compiled_nlp.compiler() is None, reason="no C compiler")


def use_cache(monkeypatch, folder, mode="auto"):
    monkeypatch.setenv("SRB_JUMP_CACHE_DIR", str(folder))
    monkeypatch.setenv("SRB_JUMP_COMPILED_NLP", mode)
    monkeypatch.setenv("SRB_JUMP_CFLAGS", "-O0")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty cache folder of its own, compiles in auto mode at -O0."""
    folder = tmp_path / "cache"
    use_cache(monkeypatch, folder)
    return folder


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    """A cache holding the wheel biped's condensed NLP, and what its compile reported."""
    folder = tmp_path_factory.mktemp("compiled")
    with pytest.MonkeyPatch.context() as mp:
        use_cache(mp, folder)
        messages = []
        nlp = planner(messages=messages).prepare(planner().default_spec())
    return folder, nlp.compiled, messages


def entries(folder):
    root = folder / "nlp"
    return sorted(p.name for p in root.iterdir() if not p.name.startswith(".")) \
        if root.is_dir() else []


def planner(robot="wheel_biped", formulation="condensed", messages=None, fallback="ipopt",
            **kw):
    config = load_planner_config().with_(knots=KNOTS, fallback_solver=fallback)
    return JumpPlanner(load_robot(robot), config, formulation=formulation,
                       progress=None if messages is None else messages.append, **kw)


def interpreted(monkeypatch, **kw):
    with monkeypatch.context() as mp:
        mp.setenv("SRB_JUMP_COMPILED_NLP", "off")
        return planner(**kw)


def same_plan(a, b):
    """Two plans of the same request: the same iterates, so the same numbers bit for bit."""
    assert a.solver.iterations == b.solver.iterations
    for name in ("position", "euler", "velocity", "forces", "foot_positions"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def check_loaded_plans(again, nlp, reference, requests):
    loaded = again.prepare(again.default_spec())
    assert loaded.compiled == nlp.compiled
    # Loaded, not built: the transcription has its numbers and no expressions.
    assert not hasattr(loaded.transcription, "g") and loaded.transcription.robot is again.robot
    assert (loaded.n_variables, loaded.n_constraints) == (nlp.n_variables, nlp.n_constraints)
    assert reference.prepare(reference.default_spec()).compiled is None
    for kw in requests:
        plan = again.solve(again.create_spec(**kw), warm_start=False)
        ref = reference.solve(reference.create_spec(**kw), warm_start=False)
        same_plan(plan, ref)
        assert plan.solver.name == "fatrop"
    return loaded, plan, ref


@needs_cc
def test_a_compiled_nlp_plans_what_the_interpreted_one_does_and_loads_without_a_build(
        compiled, monkeypatch):
    folder, entry, messages = compiled
    assert entry is not None and entry.parent == folder / "nlp"
    assert {p.name for p in entry.iterdir()} == {
        "fatrop.so", "ipopt.so", "meta.json", "transcription.pickle"}
    assert "compiling the condensed" in messages[0] and "compiled in" in messages[-1]
    use_cache(monkeypatch, folder)
    first = planner(messages=[])
    check_loaded_plans(planner(), first.prepare(first.default_spec()),
                       interpreted(monkeypatch),
                       [{"height": 0.10}, {"height": 0.10, "forward": 0.1},
                        {"height": 0.10, "yaw": 1.0}])


@needs_cc
def test_a_compiled_kinodynamic_nlp_gives_the_same_joints_and_limits(cache, monkeypatch):
    # fatrop alone: the fallback's library is the condensed test's.
    kino = {"formulation": "kinodynamic", "fallback": None}
    nlp = planner(**kino).prepare(planner().default_spec())
    assert nlp.compiled is not None and nlp.fallback is None
    reference = interpreted(monkeypatch, **kino)
    loaded, plan, ref = check_loaded_plans(
        planner(**kino), nlp, reference,
        [{"height": 0.10}, {"height": 0.15, "forward": 0.2}, {"height": 0.10, "forward": 0.1}])
    np.testing.assert_array_equal(plan.joints.position, ref.joints.position)
    # What the limits probe reads on a loaded transcription: the torque rows' bounds.
    ref_tr = reference.prepare(reference.default_spec()).transcription
    for got, want in zip(loaded.transcription.relaxed_bounds(), ref_tr.relaxed_bounds()):
        np.testing.assert_array_equal(got, want)


@needs_cc
def test_the_compiled_fallback_solves_as_the_interpreted_one(compiled, monkeypatch):
    use_cache(monkeypatch, compiled[0], "cached")
    nlp = planner().prepare(planner().default_spec())
    assert nlp.compiled is not None
    reference = interpreted(monkeypatch)
    spec = reference.create_spec(height=0.10, forward=0.1)
    ref_nlp = reference.prepare(spec)
    tr = ref_nlp.transcription
    schedule = make_schedule(reference.robot, spec)
    motion = reference_motion(reference.robot, spec, schedule)
    initial = InitialState(position=motion.position[0], euler=motion.euler[0],
                           velocity=np.zeros(3), omega=np.zeros(3))
    args = {"p": tr.pack_params(spec, schedule, motion, initial), "x0": tr.pack_guess(motion),
            "lbg": tr.lbg, "ubg": tr.ubg, "lbx": tr.lbx, "ubx": tr.ubx}
    got, want = nlp.fallback(**args), ref_nlp.fallback(**args)
    assert nlp.fallback.stats()["success"]
    assert nlp.fallback.stats()["iter_count"] == ref_nlp.fallback.stats()["iter_count"]
    np.testing.assert_allclose(np.array(got["x"]), np.array(want["x"]), rtol=0, atol=1e-9)


@needs_cc
def test_a_request_never_waits_for_a_compile_and_cached_mode_never_compiles(
        compiled, monkeypatch):
    folder = compiled[0]
    use_cache(monkeypatch, folder)
    before = entries(folder)
    messages = []
    lazy = planner(build_default=False, messages=messages)
    heavier = lazy.config.weights.with_(force=tuple(2 * w for w in lazy.config.weights.force))
    plan = lazy.solve(lazy.default_spec(weights=heavier))
    assert plan.solver.success and not messages and entries(folder) == before
    # Other weights are another NLP: the cached mode does not find it, nor compile it.
    use_cache(monkeypatch, folder, "cached")
    assert planner().prepare(planner().default_spec(weights=heavier)).compiled is None
    assert planner().prepare(planner().default_spec()).compiled is not None
    assert entries(folder) == before


def damaged_copy(compiled, cache, name, data):
    """A copy of the compiled entry in `cache` with its file `name` replaced by `data`."""
    entry = cache / "nlp" / compiled[1].name
    shutil.copytree(compiled[1], entry)
    (entry / name).write_bytes(data)
    return entry


@needs_cc
def test_an_unreadable_entry_is_compiled_again(compiled, cache, capfd):
    entry = damaged_copy(compiled, cache, "transcription.pickle", b"\x80\x05 cut short")
    nlp = planner().prepare(planner().default_spec())
    assert "unreadable" in capfd.readouterr().err
    assert nlp.compiled == entry
    assert pickle.loads((entry / "transcription.pickle").read_bytes()).n == sum(KNOTS)
    assert planner().solve(planner().default_spec()).solver.success


def test_without_a_compiler_the_nlp_stays_interpreted(cache, monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-here")
    messages = []
    p = planner(messages=messages)
    assert p.prepare(p.default_spec()).compiled is None and entries(cache) == []
    assert p.solve(p.default_spec()).solver.success
    assert len(messages) == 1 and "no C compiler" in messages[0] and "interpreted" in messages[0]


def test_a_compile_that_fails_leaves_the_interpreted_nlp_and_no_entry(cache, monkeypatch,
                                                                      tmp_path):
    broken = tmp_path / "cc"
    broken.write_text("#!/bin/sh\necho 'cc: internal error' >&2\nexit 1\n")
    broken.chmod(0o755)
    monkeypatch.setenv("CC", str(broken))
    messages = []
    p = planner(messages=messages)
    assert p.prepare(p.default_spec()).compiled is None
    assert any("failed" in m and "internal error" in m for m in messages), messages
    assert entries(cache) == [] and not list((cache / "nlp").iterdir())
    assert p.solve(p.default_spec()).solver.success


def test_a_bad_mode_names_the_variable_and_the_choices(monkeypatch):
    monkeypatch.setenv("SRB_JUMP_COMPILED_NLP", "sometimes")
    with pytest.raises(ValueError, match="SRB_JUMP_COMPILED_NLP.*auto, cached, off"):
        compiled_nlp.mode()


@needs_cc
def test_a_library_that_does_not_load_is_compiled_again(compiled, cache, capfd):
    entry = damaged_copy(compiled, cache, "fatrop.so", b"\x7fELF cut short")
    nlp = planner().prepare(planner().default_spec())
    assert "does not load" in capfd.readouterr().err
    assert nlp.compiled == entry and (entry / "fatrop.so").stat().st_size > 1000
    assert planner().solve(planner().default_spec()).solver.success
