"""The jump controller, by responsibility (no ROS, no robot names).

context       what the phases and stance controllers read (run, tick) and command
force_qp      the contact-force QP (DAQP or OSQP), built once, updated every tick
kernels       the tick's inner loops, compiled (numba) or as plain Python
estimator     measured state (sensor noise) and ground truth
jump_state    modes, the per-jump state and the plan reference at a time
stance        the stance controller chosen from the robot's contact kinds:
wheel_stance    wheels: LQR balance on the wheels, rolling contacts, reaction wheels
point_stance    point feet: force-QP stance, legs to the landing posture
phases        push, flight and landing, one class each
falls         fall detection
evaluation    settling and the srb_jump_result/1 of a finished jump
"""
