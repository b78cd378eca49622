"""Videos of the simulation: offscreen MuJoCo rendering (Mesa EGL/OSMesa) piped to ffmpeg.

`VideoWriter(path, model)` writes every frame it is called with; `JumpVideo(sim, path)` is the
node-side recorder: `start()` at the trigger, `capture()` every tick (renders at the frame
rate of simulated time), `finish()` closes the file of that jump and returns its path,
`close()` at shutdown.

A model whose robot has no geom in the groups MuJoCo draws by default (0-2), such as a
Menagerie model without its visual meshes (collision geoms in group 3), is drawn with the
group of its collision geoms switched on (`scene_option`), here and in the viewer.
"""

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np


def hidden_groups(model):
    """Geom groups to switch on so that the robot is seen: () when it has a visible geom."""
    robot = model.geom_bodyid != 0
    shown = robot & (model.geom_group < 3) & (model.geom_rgba[:, 3] > 0)
    if shown.any() or not robot.any():
        return ()
    return tuple(sorted({int(g) for g in model.geom_group[robot] if 0 <= g < 6}))


def scene_option(model, option=None):
    """MjvOption (or `option`, changed in place) that draws the robot; None: the defaults do.

    Says once on stderr which groups it switched on.
    """
    import mujoco

    from srb_jump_planner.model_import import say

    groups = hidden_groups(model)
    if not groups:
        return option
    option = mujoco.MjvOption() if option is None else option
    for g in groups:
        option.geomgroup[g] = 1
    say(f"the robot has no geom in the groups drawn by default (0-2): drawing geom group "
        f"{', '.join(map(str, groups))} (its collision geoms)")
    return option


def _check_gl_backend():
    """A clear error where MuJoCo chose GLFW (at its import) on a machine without a display."""
    from mujoco.rendering.classic import gl_context

    context = getattr(gl_context, "GLContext", None)
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if headless and context is not None and context.__module__.startswith("mujoco.glfw"):
        raise RuntimeError("video: MuJoCo was imported with its GLFW back end and there is no "
                           "display; set MUJOCO_GL=egl before MuJoCo is imported (the srb-jump "
                           "commands and the nodes do so themselves)")


class VideoWriter:
    """Offscreen MuJoCo renderer whose frames are piped to ffmpeg (H.264 MP4)."""

    def __init__(self, path, model, width=640, height=480, fps=30):
        if shutil.which("ffmpeg") is None:
            raise RuntimeError("video: ffmpeg is not installed (Debian package 'ffmpeg')")
        import mujoco

        _check_gl_backend()

        self.path = str(path)
        self.width, self.height, self.fps = width, height, fps
        try:
            self.renderer = mujoco.Renderer(model, height, width)
        except Exception as exc:  # noqa: BLE001 - GL back ends fail in many ways
            raise RuntimeError(f"video: offscreen rendering failed with MUJOCO_GL="
                               f"{os.environ.get('MUJOCO_GL')} ({exc}); Mesa's EGL "
                               f"(libegl1, libegl-mesa0, libgl1-mesa-dri) or OSMesa "
                               f"(libosmesa6) is needed") from None
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance = 1.3
        self.camera.elevation = -12
        self.camera.azimuth = 120
        self.option = scene_option(model)
        self.frames = 0
        self.proc = subprocess.Popen(
            ["ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24",
             "-s", f"{width}x{height}", "-r", str(fps), "-i", "-", "-an", "-c:v", "libx264",
             "-pix_fmt", "yuv420p", "-preset", "veryfast", self.path],
            stdin=subprocess.PIPE)

    def __call__(self, sim):
        """Render the current state of `sim` as one frame."""
        com = sim.data.subtree_com[sim.rm.base_body]
        self.camera.lookat[:] = [com[0], com[1], 0.15]
        self.renderer.update_scene(sim.data, self.camera, scene_option=self.option)
        img = self.renderer.render()
        self.proc.stdin.write(np.ascontiguousarray(img).tobytes())
        self.frames += 1

    def close(self):
        """Finish the file; returns its path."""
        self.proc.stdin.close()
        rc = self.proc.wait()
        self.renderer.close()
        if rc != 0:
            raise RuntimeError(f"video: ffmpeg exited with {rc}")
        return self.path


class JumpVideo:
    """One MP4 per jump for a driver that steps the simulation itself (the ROS node).

    path: file of the first jump; later jumps get `_2`, `_3`, ... before the suffix.
    """

    def __init__(self, sim, path, fps=30, width=640, height=480):
        # What would fail at the first trigger fails here, at start-up, with the reason.
        if shutil.which("ffmpeg") is None:
            raise RuntimeError("video: ffmpeg is not installed (Debian package 'ffmpeg')")
        if not Path(path).parent.is_dir():
            raise RuntimeError(f"video: folder {Path(path).parent} does not exist")
        _check_gl_backend()
        self.sim, self.base = sim, Path(path)
        self.fps, self.size = fps, (width, height)
        self.count = 0
        self.writer = None
        self.next_frame = 0.0

    def start(self):
        """Begin recording (call at the trigger); a recording in progress is finished first."""
        if self.writer is not None:
            self.finish()
        self.count += 1
        path = self.base if self.count == 1 else self.base.with_name(
            f"{self.base.stem}_{self.count}{self.base.suffix}")
        self.writer = VideoWriter(path, self.sim.model, *self.size, fps=self.fps)
        self.next_frame = self.sim.time

    def capture(self):
        """Call every tick: renders a frame when one is due in simulated time."""
        if self.writer is not None and self.sim.time >= self.next_frame:
            self.writer(self.sim)
            self.next_frame += 1.0 / self.fps

    def finish(self):
        """Stop recording; returns the file's path (None if nothing was recording)."""
        if self.writer is None:
            return None
        path = self.writer.close()
        self.writer = None
        return path

    def close(self):
        """Finish any recording (call at shutdown)."""
        self.finish()
