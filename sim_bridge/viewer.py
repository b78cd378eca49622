"""Interactive MuJoCo passive viewer: space = jump, up/down = stand height +-1 cm, r = reset."""

import time


def run_viewer(plan, perturb=None, config=None, robot=None):
    """Open the viewer on a balancing robot with `plan` armed; returns an exit code."""
    import mujoco.viewer

    from sim_bridge.media import scene_option
    from sim_bridge.simulation import Mode, Simulation

    sim = Simulation(stand_height=plan.stand_height, perturb=perturb, config=config,
                     robot=robot or plan.robot_name)
    sim.arm(plan)
    keys = []

    def on_key(keycode):
        keys.append(keycode)

    with mujoco.viewer.launch_passive(sim.model, sim.data, key_callback=on_key) as view:
        with view.lock():
            scene_option(sim.model, view.opt)     # a collision-only model: its geoms shown
        while view.is_running():
            t0 = time.perf_counter()
            while keys:
                k = keys.pop(0)
                if k == 32:  # space
                    if sim.mode == Mode.STANDING:
                        sim.arm(sim.last_plan or plan)
                    sim.trigger()
                elif k in (265, 264):  # up, down
                    lo, hi = sim.height_range
                    h = sim.stand_height + (0.01 if k == 265 else -0.01)
                    sim.set_stand_height(min(max(h, lo), hi))
                elif k in (82, 114):  # r
                    sim.reset()
                    sim.arm(plan)
            sim.step_for(1.0 / 60.0)
            while sim.results:
                print(sim.results.popleft().to_dict())
            view.sync()
            dt = time.perf_counter() - t0
            if dt < 1.0 / 60.0:
                time.sleep(1.0 / 60.0 - dt)
    return 0
