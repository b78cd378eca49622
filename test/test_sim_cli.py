"""`srb-jump sim`: result file, plot and video media, perturbation errors."""

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from PIL import Image
from reference_plan import planner_or_reference_plan

from srb_jump_apps.cli import main


def _render_problem():
    """Why offscreen video cannot work here (None if it can)."""
    if shutil.which("ffmpeg") is None:
        return "Debian package ffmpeg missing"
    try:
        import mujoco

        model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
        mujoco.Renderer(model, 32, 32).close()
    except Exception as exc:  # noqa: BLE001
        return f"no offscreen GL context (Mesa EGL: libegl1 libegl-mesa0 libgl1-mesa-dri): {exc}"
    return None


RENDER_PROBLEM = _render_problem()
needs_video = pytest.mark.skipif(RENDER_PROBLEM is not None, reason=str(RENDER_PROBLEM))


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    plan, _ = planner_or_reference_plan(height=0.10)
    path = tmp_path_factory.mktemp("plan") / "plan.json"
    path.write_text(json.dumps(plan))
    return path


def test_cli_writes_result_and_plot(plan_file, tmp_path, capsys):
    out, png = tmp_path / "r.json", tmp_path / "r.png"
    rc = main(["sim", "--plan", str(plan_file), "--out", str(out), "--plot", str(png),
               "--stand-time", "0.5", "--settle-time", "0.2"])
    assert rc == 0
    data = json.loads(out.read_text())
    assert data["format"] == "srb_jump_result/1" and data["success"]
    with Image.open(png) as img:
        assert img.size == (800, 900)
        # a real chart, not a blank canvas
        colors = img.convert("RGB").getcolors(maxcolors=1 << 20)
        assert colors is not None and len(colors) > 50
    assert '"success": true' in capsys.readouterr().out


@needs_video
def test_cli_video_is_a_real_mp4_of_the_expected_size(plan_file, tmp_path):
    mp4 = tmp_path / "jump.mp4"
    rc = main(["sim", "--plan", str(plan_file), "--video", str(mp4), "--stand-time", "0.3",
               "--settle-time", "0"])
    assert rc == 0
    assert mp4.stat().st_size > 10_000
    probe = subprocess.run(
        ["ffprobe", "-v", "error", "-select_streams", "v:0", "-count_frames", "-show_entries",
         "stream=width,height,codec_name,nb_read_frames", "-of", "json", str(mp4)],
        capture_output=True, text=True, check=True)
    stream = json.loads(probe.stdout)["streams"][0]
    assert (stream["width"], stream["height"]) == (640, 480)
    assert stream["codec_name"] == "h264"
    assert int(stream["nb_read_frames"]) >= 30  # >= 1 s at 30 fps
    # frames are not all black
    frame = tmp_path / "f.png"
    subprocess.run(["ffmpeg", "-loglevel", "error", "-y", "-ss", "0.5", "-i", str(mp4),
                    "-frames:v", "1", str(frame)], check=True)
    with Image.open(frame) as img:
        lo, hi = img.convert("L").getextrema()
        assert hi - lo > 50


@pytest.mark.parametrize("perturb, word", [("mass=2", "mass"), ("wind=1", "wind"),
                                           ("tilt=x", "tilt")])
def test_cli_bad_perturbation_names_key_and_range(plan_file, perturb, word, capsys):
    rc = main(["sim", "--plan", str(plan_file), "--perturb", perturb])
    assert rc == 2
    err = capsys.readouterr().err
    assert word in err and "allowed" in err


def test_cli_missing_plan_is_a_user_error(tmp_path, capsys):
    rc = main(["sim", "--plan", str(tmp_path / "nope.json")])
    assert rc == 2
    assert "no such file" in capsys.readouterr().err


@needs_video
def test_jump_video_for_a_node_writes_one_file_per_jump(plan_file, tmp_path):
    from sim_bridge.media import JumpVideo
    from sim_bridge.simulation import Simulation

    plan = json.loads(plan_file.read_text())
    sim = Simulation(stand_height=plan["stand_height"])
    video = JumpVideo(sim, tmp_path / "jump.mp4")
    paths = []
    for _ in range(2):
        sim.arm(plan)
        sim.step_for(0.1)
        assert sim.trigger()
        video.start()
        while not sim.results:
            sim.step()
            video.capture()
        sim.results.popleft()
        paths.append(video.finish())
    video.close()
    assert [Path(p).name for p in paths] == ["jump.mp4", "jump_2.mp4"]
    for path in paths:
        assert Path(path).stat().st_size > 5_000


@pytest.mark.parametrize("environ, renders, chosen", [
    ({}, True, "egl"),                               # headless: EGL
    ({"DISPLAY": ":0"}, True, None),                 # a display: MuJoCo's own default (GLFW)
    ({"MUJOCO_GL": "osmesa"}, True, "osmesa"),       # the user's choice stays
    ({}, False, "disable"),                          # the planner never renders
    ({"DISPLAY": ":0"}, False, "disable"),
    ({"MUJOCO_GL": "egl"}, False, "egl"),
])
def test_gl_back_end_is_chosen_before_mujoco_is_imported(environ, renders, chosen):
    from srb_jump_apps.process import choose_gl_backend

    choose_gl_backend(environ, renders=renders)
    assert environ.get("MUJOCO_GL") == chosen


@needs_video
def test_video_works_with_no_gl_variable_set(plan_file, tmp_path):
    """As a user runs it after set-up: no MUJOCO_GL, no display; nothing written beside."""
    import os
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY",
                                                            "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM")}
    mp4 = tmp_path / "jump.mp4"
    proc = subprocess.run([sys.executable, "-m", "srb_jump_apps.cli", "sim", "--plan",
                           str(plan_file), "--video", str(mp4), "--stand-time", "0.3",
                           "--settle-time", "0"], env=env, cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert mp4.stat().st_size > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["jump.mp4"]


def test_mujoco_warnings_go_to_stderr_not_a_log_file_in_the_working_folder(tmp_path):
    import sys

    code = ("import mujoco, sim_bridge.simulation\n"
            "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><body><freejoint/>"
            "<geom size=\"0.1\"/></body></worldbody></mujoco>')\n"
            "d = mujoco.MjData(m); d.qvel[:] = 1e30; mujoco.mj_step(m, d)\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "MuJoCo warning: Nan, Inf or huge value in QVEL" in proc.stderr
    assert list(tmp_path.iterdir()) == []
