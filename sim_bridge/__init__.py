"""MuJoCo simulation of the jump: robot model, controllers, headless runner (no ROS imports).

Modules:
  model       a robot's MuJoCo model (config/robots/<name>/model.xml via its robot description),
              perturbations, named indices, stand postures
  simulation  `Simulation`: the controller state machine at 1 kHz and the accessors a node
              needs, `status()` a `SimStatus`; the parts are in `control/` (the controllers'
              `ControlContext`, `Tick` and `Command`, force QP, estimator, stance controllers
              chosen by contact kind, push/flight/landing phases, falls, evaluation)
  config      the typed `SimConfig` (config/sim.yaml as the base, the robot's sim.yaml, the
              user's file; `SimConfig.with_` for changes), the `plan_gate` section included
  plan_gate   what a plan must satisfy to be armed (robot, limits, phases, reach, the
              plan's own Eqs 1-7); `Simulation.arm` runs it, `PlanRejected` names why
  result      `JumpResult`, one simulated jump's outcome, and its file srb_jump_result/1
  runner      `run_jump(plan, perturb=...)` -> `JumpResult`; result/plot files
  pacing      real-time pacing of the simulation clock
  media       offscreen video (Mesa EGL/OSMesa + ffmpeg): `VideoWriter`, `JumpVideo`
  viewer      the interactive MuJoCo passive viewer

`srb-jump sim` and sweeps are in srb_jump_apps, sim_node in srb_jump_ros.

Driving a `Simulation` (what the ROS node does):
    sim = Simulation(stand_height=0.18, perturb="noise=1.0", robot="wheel_biped")
    sim.arm(plan)            # JumpPlan or a plan file; the plan gate's ValueError
                             # names the field and the bound it breaks
    sim.step_for(0.5)        # or sim.step() per 1 ms tick
    sim.trigger()            # False unless ARMED
    while not sim.results: sim.step()
    result = sim.results.popleft()   # or sim.on_result = callback
"""
