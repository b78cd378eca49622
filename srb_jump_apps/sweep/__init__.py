"""Sweeps at scale: plan and simulate many jumps on all local cores or on a Ray cluster.

A sweep is a grid of jump requests (height x forward x lateral x yaw x stand height) times an
optional set of Monte Carlo perturbations (mass, friction, initial tilt, sensor noise). Each case
is one task: plan the request, then simulate the plan headless (`tasks.run_case`, the only module
that touches the planner and the simulator). The parts:

    cases     the sweep definition (`SweepDefinition`), its cases and their stable ids, the
              command that reproduces one case
    tasks     run_case(case) -> row dict, with a planner kept per worker process
    engine    a process pool (default) or Ray tasks; rows come back as each case finishes
    store     the output folder: sweep.json, rows.jsonl (one row per finished case, appended
              and flushed at once), the final Parquet or CSV table
    summary   success rates with Wilson 95 % intervals, overall and per grid cell; errors
    figures   envelope heatmaps over two grid axes, robustness histograms
    progress  the progress bar on stderr
    cli       `srb-jump sweep`

No ROS is imported anywhere here.
"""
