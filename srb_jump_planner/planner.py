"""JumpPlanner: builds the jump NLP once and re-solves it per request.

Layers: `dynamics` (model as casadi Functions) -> `formulation` (costs, constraint families)
-> `transcription` (seed, condensed or kinodynamic decision vector) -> solver choice (here:
IPOPT or fatrop through casadi nlpsol). The knot counts of the phases are fixed by the config and
everything a request changes - stand height, displacement, yaw, take-off height and speed,
each phase's time step, reference, contact points - is a parameter of the built NLP, so one
NLP (per robot, solver, formulation and cost weights) serves every request.
"""

import collections
import time
import uuid

import casadi as ca
import numpy as np

from . import compiled_nlp
from .dynamics import SrbModel
from .errors import InfeasibleError, SolverError
from .joint_plan import attach_joints
from .kinematics import leg_kinematics
from .plan import JumpPlan, PhaseSpan, PlanMetrics, PlanRobot, SolverInfo, Takeoff
from .reference import make_schedule, reference_motion
from .schedule import PHASES, Phase
from .spec import JumpSpec, max_rise
from .transcription import TRANSCRIPTIONS, InitialState

_TIMEOUT_STATUS = ("Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded")
FATROP_ACCEPTABLE = 2   # fatrop's IpSolverReturnFlag::StopAtAcceptablePoint


class Deadline(ca.Callback):
    """IPOPT iteration callback that stops the solve once a wall-clock deadline has passed.

    IPOPT's own max_wall_time is fixed when the solver is built; the deadline is set per call
    (`at`, a time.perf_counter() value), so a fallback solve gets only what is left of the
    request's time limit.
    """

    def __init__(self, n_x, n_g, n_p):
        """Create the callback for an NLP with n_x variables, n_g rows and n_p parameters."""
        ca.Callback.__init__(self)
        self._sizes = {"x": n_x, "lam_x": n_x, "g": n_g, "lam_g": n_g, "lam_p": n_p, "f": 1}
        self.at = float("inf")
        self.construct("deadline", {})

    def get_n_in(self):
        """Inputs: the solver's outputs at the current iterate."""
        return ca.nlpsol_n_out()

    def get_n_out(self):
        """One output: non-zero stops the solver."""
        return 1

    def get_name_in(self, i):
        """Name of input i."""
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        """Name of the output."""
        return "stop"

    def get_sparsity_in(self, i):
        """Dense column of the size of input i."""
        return ca.Sparsity.dense(self._sizes.get(ca.nlpsol_out(i), 0), 1)

    def eval(self, arg):
        """Stop when the deadline has passed."""
        return [1 if time.perf_counter() > self.at else 0]

    @property
    def passed(self):
        """Whether the deadline has passed."""
        return time.perf_counter() > self.at


def solver_options(config, solver, equality, deadline=None, formulation=None):
    """Casadi nlpsol options for `solver` with the settings of `config` (PlannerConfig).

    deadline: a Deadline callback that stops IPOPT at the request's time limit.
    formulation "kinodynamic": fatrop also stops at an acceptable point (the config's
    kinodynamic.acceptable_tol for acceptable_iter iterations in a row, constraints within
    the tolerance), where the legs' curvature can stall its dual convergence.
    """
    common = {"expand": bool(config.expand), "print_time": False, "error_on_fail": False}
    if solver == "ipopt":
        if deadline is not None:
            common["iteration_callback"] = deadline
        return {**common, "ipopt": {
            "print_level": 0, "sb": "yes", "tol": config.tolerance,
            "constr_viol_tol": config.tolerance, "max_iter": config.max_iter,
            "max_wall_time": config.time_limit_s, "linear_solver": config.linear_solver,
            "hessian_approximation": "exact", "mu_strategy": "adaptive"}}
    # fatrop has no wall-clock option: the limit is checked after the solve (SolverError).
    fatrop = {"print_level": 0, "tolerance": config.tolerance,
              "max_iter": config.fatrop_max_iter}
    if formulation == "kinodynamic":
        fatrop.update(tol_acceptable=config.kinodynamic.acceptable_tol,
                      acceptable_iter=config.kinodynamic.acceptable_iter,
                      constr_viol_tol=config.tolerance)
    return {**common, "structure_detection": "auto", "equality": list(equality),
            "fatrop": fatrop}


class _BuiltNlp:
    """One transcription with its solver Functions and the last solution.

    The solvers evaluate the NLP's compiled functions when the cache holds them
    (compiled_nlp; `compiled` is then the cache entry's folder), else CasADi's interpreted
    ones, compiled into the cache on the way when `compile_missing`, the mode is "auto" and
    a C compiler is present (`progress(message)` hears about it). last: None, or the last
    solution's x and lam_g (for warm starts); last_arrays: its KnotArrays (with the joint
    angles of a kinodynamic plan).
    """

    def __init__(self, model, config, solver, formulation, schedule, weights, progress=None,
                 compile_missing=True):
        t0 = time.perf_counter()
        legs = {}
        if formulation == "kinodynamic":
            legs = dict(joint_margin=config.kinodynamic.joint_margin,
                        joint_rate_weight=config.kinodynamic.joint_rate_weight,
                        reach_margin=config.kinodynamic.reach_margin,
                        force_headroom=config.kinodynamic.force_headroom)
        settings = dict(max_tilt=float(np.radians(config.max_tilt_deg)) if model.attitude
                        else None, rolling_weight=config.rolling_weight, **legs)
        # The fallback is built now too: a request that needs it must not pay for a build.
        fallback = config.fallback_solver
        names = [solver] + ([fallback] if fallback not in (None, solver) else [])
        self.compiled = None
        key, entry, mode = None, None, compiled_nlp.mode()
        if mode != "off":
            key = compiled_nlp.nlp_key(
                model.robot, _legs_fingerprint(model.robot),
                dict(formulation=formulation, attitude=model.attitude,
                     phase_index=np.asarray(schedule.phase_index).tolist(),
                     in_contact=np.asarray(schedule.in_contact).tolist(),
                     weights=weights.as_tuple() if weights is not None else None,
                     expand=bool(config.expand), **settings),
                names, compiled_nlp.compiler() or "")
            entry = compiled_nlp.load(key, names, model.robot, model)
        solvers = None
        if entry is not None:
            solvers = self._use(entry, config, solver)
        if solvers is None:
            self.transcription = TRANSCRIPTIONS[formulation](
                model, schedule.phase_index, schedule.in_contact, weights=weights, **settings)
            self._set_deadline()
            solvers = {name: self._build(config, name) for name in names}
            if mode == "auto" and compile_missing and self._compilable(names, progress):
                entry = self._compile(key, solvers, names, model, progress)
                compiled = self._use(entry, config, solver) if entry is not None else None
                solvers = compiled or solvers
        self._fallback_library = None
        if self.compiled is not None and len(names) > 1:
            # A compiled fallback loads in tens of milliseconds: on its first use.
            self._fallback_library = (config, fallback, entry.libraries[fallback])
        self.solver = solvers[solver]
        self._fallback = solvers.get(fallback) if len(names) > 1 else None
        self.setup_time_s = time.perf_counter() - t0
        self.last = None
        self.last_arrays = None

    def _set_deadline(self):
        tr = self.transcription
        self.deadline = Deadline(tr.sizes["w"], tr.sizes["g"], tr.sizes["p"])

    def _use(self, entry, config, solver):
        """{solver: Function} on a cache entry's library, or None (then it is removed).

        The entry's transcription becomes this NLP's when its library loads; a library
        that does not (another machine's, cut short) is compiled again.
        """
        full = getattr(self, "transcription", None)
        if full is None:
            # Loaded, not built: the cached numbers. (A build keeps its own transcription and
            # the deadline its interpreted solvers were built with.)
            self.transcription = entry.transcription
            self._set_deadline()
        try:
            loaded = {solver: self._load(config, solver, entry.libraries[solver])}
        except RuntimeError as exc:
            compiled_nlp.warn(f"compiled NLP {entry.folder} does not load "
                              f"({str(exc).splitlines()[-1][:200]}); it is compiled again")
            compiled_nlp.discard(entry.folder)
            self.transcription = full
            return None
        self.compiled = entry.folder
        return loaded

    @property
    def fallback(self):
        """The fallback solver's Function (None: no fallback)."""
        if self._fallback is None and self._fallback_library is not None:
            self._fallback = self._load(*self._fallback_library)
            self._fallback_library = None
        return self._fallback

    def _options(self, config, solver):
        tr = self.transcription
        return solver_options(config, solver, tr.equality, self.deadline, tr.name)

    def _build(self, config, solver):
        tr = self.transcription
        return ca.nlpsol(f"jump_{tr.name}_{solver}", solver, tr.nlp,
                         self._options(config, solver))

    def _load(self, config, solver, library):
        """The solver on the compiled functions of `library`.

        fatrop gets the stage structure the interpreted NLP had
        (`Transcription.stage_structure`).
        """
        tr = self.transcription
        options = {**self._options(config, solver), "expand": False}
        if solver == "fatrop":
            options.update(structure_detection="manual", **tr.stage_structure)
        return ca.nlpsol(f"jump_{tr.name}_{solver}", solver, str(library), options)

    def _compilable(self, names, progress):
        if compiled_nlp.compiler() is None:
            (progress or compiled_nlp.warn)(
                "no C compiler found (cc, gcc or $CC): the NLP stays interpreted")
            return False
        # fatrop on compiled functions needs the stages given; the seed's NLP has none.
        return "fatrop" not in names or self.transcription.stage_structure is not None

    def _compile(self, key, solvers, names, model, progress):
        tr = self.transcription
        say = progress or compiled_nlp.warn
        say(f"compiling the {tr.name} jump NLP ({' + '.join(names)}, "
            f"{tr.sizes['w']} variables) for this machine, once: a minute or more; later "
            f"runs load it from {compiled_nlp.cache_dir()}")
        t0 = time.perf_counter()
        if compiled_nlp.compile_nlp(key, tr, solvers, names[0], say) is None:
            return None
        entry = compiled_nlp.load(key, names, model.robot, model)
        if entry is not None:
            say(f"compiled in {time.perf_counter() - t0:.0f} s")
        return entry

    @property
    def n_variables(self):
        """Number of decision variables."""
        return self.transcription.sizes["w"]

    @property
    def n_constraints(self):
        """Number of constraint rows."""
        return self.transcription.sizes["g"]


def _legs_fingerprint(robot):
    """The numbers of a robot's leg kinematics ("" without an MJCF model)."""
    if getattr(robot, "mj_model", None) is None:
        return ""
    return repr(leg_kinematics(robot))


class JumpPlanner:
    """Plans jumps for one robot; the NLP is built once and re-parameterised per request.

    solver: "ipopt" | "fatrop"; formulation: "seed" | "condensed" | "kinodynamic" (the
    condensed one plus the legs' joint angles, kinematics and motor torques); model: "srb" |
    "xyz"
    (defaults from `config`). The NLP is built in the constructor (build_default) and serves
    every request with the config's knot counts and weights; requests with other weights
    build one more on first use (kept, least recently used first out).
    """

    def __init__(self, robot, config, solver=None, formulation=None, model=None,
                 build_default=True, progress=None, compile=True):
        """Create the planner and build the NLP of the default vertical jump.

        compile: whether `prepare` compiles an NLP the cache of compiled NLPs does not hold
        yet (compiled_nlp; about a minute, once per machine). A request never waits for a
        compile: `solve` builds what it lacks interpreted. progress(message): where a
        compile is reported (default: stderr).
        """
        self.progress = progress
        self.compile = bool(compile)
        solver = config.solver if solver is None else solver
        formulation = config.formulation if formulation is None else formulation
        model = config.model if model is None else model
        # with_ checks the choices (ConfigError names the field and lists them).
        self.config = config.with_(solver=solver, formulation=formulation, model=model)
        self.robot = robot
        self.solver_name, self.formulation, self.model_name = solver, formulation, model
        self.model = SrbModel(robot, attitude=(model == "srb"))
        self._built = collections.OrderedDict()  # least recently used first
        self.builds = 0  # NLP constructions so far (the service should need one)
        if build_default:
            self.prepare(self.default_spec())

    def default_spec(self, **overrides):
        """The default request: a vertical jump of 10 cm at the robot's stand height."""
        kw = {"height": 0.10}
        kw.update(overrides)
        return JumpSpec.create(self.robot, self.config, **kw)

    def create_spec(self, **kwargs):
        """Validated JumpSpec for this planner's robot and config (see JumpSpec.create)."""
        return JumpSpec.create(self.robot, self.config, **kwargs)

    def prepare(self, spec, compile=None):
        """Build (or fetch) the NLP for `spec`; returns it.

        compile: compile it into the cache if it is not there (default: the planner's
        `compile`).

        The cost weights are baked into the NLP as constants (faster solves than weights as
        parameters), so a request with other weights than the config's builds once more.
        """
        key = self._key(spec)
        if key in self._built:
            self._built.move_to_end(key)
            return self._built[key]
        # Each built NLP holds tens of MB of expanded functions: keep the recent ones only.
        self.builds += 1
        while len(self._built) >= self.config.max_built_nlps:
            self._built.popitem(last=False)
        schedule = make_schedule(self.robot, spec)
        self._built[key] = _BuiltNlp(self.model, self.config, self.solver_name,
                                     self.formulation, schedule, spec.weights, self.progress,
                                     self.compile if compile is None else compile)
        return self._built[key]

    @staticmethod
    def _key(spec):
        return spec.schedule.shape, spec.weights.as_tuple()

    def setup_time_s(self, spec=None):
        """Construction time of the NLP for `spec` (default jump if None) [s]."""
        return self.prepare(spec or self.default_spec()).setup_time_s

    @staticmethod
    def _status(solver_fn, deadline):
        """(status name, iterations, success) of the last call of `solver_fn`."""
        stats = solver_fn.stats()
        status = stats.get("return_status", "unknown")
        success = bool(stats.get("success", False))
        if not isinstance(status, str):  # fatrop reports an int flag; use casadi's name
            status = str(stats.get("unified_return_status", status))
            if stats.get("fatrop", {}).get("return_flag") == FATROP_ACCEPTABLE:
                # Stopped at a point within the acceptable tolerances (solver_options of the
                # kinodynamic form), as IPOPT's Solved_To_Acceptable_Level: feasible to the
                # tolerance, near-KKT.
                status, success = "Solved_To_Acceptable_Level", True
        if status == "User_Requested_Stop" and deadline.passed:
            status = "Maximum_WallTime_Exceeded"
        return status, int(stats.get("iter_count", -1)), success

    def solve(self, spec, warm_start=None, repeat=1):
        """Solve `spec` (a JumpSpec) and return a JumpPlan.

        warm_start: start from the previous solution of the same NLP (config default);
        repeat: solve that many times from the cold guess, timing each (the plan is the last).
        The time limit bounds the whole request, the fallback solver included: a solve that
        succeeds within it is a success, one that does not finish within it is a timeout.
        Raises SolverError when the solver fails or exceeds the time limit, InfeasibleError
        when a kinodynamic request needs more than a joint gives (torque or range).
        """
        if not isinstance(spec, JumpSpec):
            raise TypeError("spec must be a JumpSpec (use JumpSpec.create)")
        built_before = self._key(spec) in self._built
        nlp = self.prepare(spec, compile=False)
        tr = nlp.transcription
        refusal = tr.request_refusal(spec)
        if refusal is not None:
            raise refusal
        schedule = make_schedule(self.robot, spec)
        reference = reference_motion(self.robot, spec, schedule)
        # The jump starts at rest in the reference's first pose.
        initial = InitialState(position=reference.position[0], euler=reference.euler[0],
                               velocity=np.zeros(3), omega=np.zeros(3))
        params = tr.pack_params(spec, schedule, reference, initial)
        cold = tr.pack_guess(reference)
        warm = self.config.warm_start if warm_start is None else warm_start
        limit = self.config.time_limit_s
        times = []
        for _ in range(max(1, int(repeat))):
            use_warm = warm and nlp.last is not None and repeat <= 1
            t0 = time.perf_counter()
            try:
                attempt = self._attempt(nlp, params, cold, use_warm, t0 + limit, schedule)
            except InfeasibleError:
                nlp.last = None
                raise
            times.append(time.perf_counter() - t0)
            sol, solver_name, status, iterations, ok, fallback_from = attempt
            if not ok:
                break
        warm_used = use_warm and fallback_from is None  # the fallback starts cold
        elapsed = times[-1]
        timeout = not ok and (status in _TIMEOUT_STATUS or elapsed > limit)
        if not ok:
            nlp.last = None
            hint = ""
            if spec.height > 0.8 * max_rise(self.robot):
                hint = (f"; the rise is close to the bound {max_rise(self.robot):.3f} m: a "
                        "longer push_duration or a lower stand_height helps")
            tried = f"{fallback_from} then {solver_name}" if fallback_from else solver_name
            raise SolverError(
                f"{tried} did not solve the jump NLP ({self.formulation}, "
                f"N={spec.schedule.n_knots}): status {status} after {iterations} iterations in "
                f"{elapsed:.3f} s" + (f" (time limit {limit} s)" if timeout else "") + hint,
                status=status, timeout=timeout, iterations=iterations)
        arrays = nlp.last_arrays = tr.knot_arrays(sol["x"], params)
        nlp.last = {"x": np.array(sol["x"]).ravel(), "lam_g": np.array(sol["lam_g"]).ravel()}
        solver_info = SolverInfo(
            name=solver_name, fallback_from=fallback_from, formulation=self.formulation,
            model=self.model_name, status=status, success=True, iterations=iterations,
            solve_time_s=elapsed, setup_time_s=0.0 if built_before else nlp.setup_time_s,
            nlp_setup_time_s=nlp.setup_time_s, solve_times_s=tuple(times),
            warm_start=bool(warm_used), cost=float(sol["f"]), n_variables=nlp.n_variables,
            n_constraints=nlp.n_constraints, time_limit_s=limit)
        return _make_plan(self.robot, spec, schedule, arrays, solver_info)

    def _attempt(self, nlp, params, cold, use_warm, deadline, schedule):
        """One request: the configured solver, then the fallback with the time that is left.

        A kinodynamic NLP that the configured solver does not solve while its last iterate
        presses on a joint limit goes to the limits probe (`_probe_limits`) before the
        fallback: the probe's plan is the plan, its refusal stands when the fallback fails
        too. Returns (solution, solver name, status, iterations, success, fallback_from).
        """
        tr = nlp.transcription
        args = {"p": params, "lbg": tr.lbg, "ubg": tr.ubg, "lbx": tr.lbx, "ubx": tr.ubx,
                "x0": cold}
        if use_warm:
            args.update(x0=nlp.last["x"], lam_g0=nlp.last["lam_g"])
        nlp.deadline.at = deadline
        solver_fn, name = nlp.solver, self.solver_name
        sol = solver_fn(**args)
        status, iterations, ok = self._status(solver_fn, nlp.deadline)
        refusal = None
        if not ok and hasattr(tr, "limits_binding") and not nlp.deadline.passed \
                and tr.limits_binding(np.array(sol["x"]).ravel(), params):
            probe, refusal = self._probe_limits(nlp, {**args, "x0": cold}, schedule)
            if probe is not None:
                sol, probe_iterations, status = probe
                return sol, name, status, iterations + probe_iterations, True, None
        if not ok and nlp.fallback is not None and not nlp.deadline.passed:
            # fatrop has no globalisation as robust as IPOPT's restoration phase; the same
            # NLP goes to the fallback solver, from the cold guess, with what is left.
            args.update(x0=cold)
            args.pop("lam_g0", None)
            sol = nlp.fallback(**args)
            status, iterations, ok = self._status(nlp.fallback, nlp.deadline)
            if ok or refusal is None:
                return sol, self.config.fallback_solver, status, iterations, ok, name
        if refusal is not None:
            raise refusal
        return sol, name, status, iterations, ok, None

    def _probe_limits(self, nlp, args, schedule):
        """Solve a failed kinodynamic NLP again with its joint limits relaxed.

        The motor torque limits are lifted and the joint ranges widened
        (transcription.relaxed_bounds). Returns (plan, refusal): plan = (solution,
        iterations, status) when that solution stays within every limit (the limits it
        lifted were not what failed: it solves the NLP itself); refusal = InfeasibleError
        naming the joint, the amount and the phase when the plan without the limits needs
        more than a joint gives (it is raised when no solver finds a plan within them).
        (None, None) when the relaxed NLP does not solve either.
        """
        tr = nlp.transcription
        lbg, ubg, lbx, ubx = tr.relaxed_bounds()
        sol = nlp.solver(**{**args, "lbg": lbg, "ubg": ubg, "lbx": lbx, "ubx": ubx})
        status, iterations, ok = self._status(nlp.solver, nlp.deadline)
        if not ok:
            return None, None
        w = np.array(sol["x"]).ravel()
        refusal = tr.limit_refusal(w, args["p"], schedule)
        if refusal is None and not tr.limit_violations(w, args["p"], tol=1e-6):
            return (sol, iterations, status), None
        return None, refusal


def _make_plan(robot, spec, schedule, arrays, solver_info):
    """The JumpPlan of a solution: `arrays` (KnotArrays) on `schedule` (ContactSchedule)."""
    sched = spec.schedule
    t = schedule.t
    forces, feet = arrays.forces, arrays.feet
    g_vec = robot.gravity_vector
    takeoff = Takeoff.of_knots(t, arrays.position, arrays.velocity,
                               schedule.takeoff_knot, sched.dt(Phase.FLIGHT), g_vec,
                               arrays.integration)
    flight_rise = float(takeoff.flight_rise(robot.g))
    apex = takeoff.height + flight_rise
    # Each phase starts where the one before ends; the last ends at the last knot.
    phases = tuple(PhaseSpan(phase=p, t_start=sched.start(p),
                             t_end=float(t[-1]) if p is PHASES[-1] else sched.start(p + 1),
                             dt=sched.dt(p), knots=sched.n(p)) for p in PHASES)
    final = arrays.position[-1]
    stance = schedule.in_contact
    steps = np.abs(np.diff(forces, axis=0))[(stance[1:] & stance[:-1])
                                            & (schedule.phase_index[1:]
                                               == schedule.phase_index[:-1])[:, None]]
    rolled = []
    for ph in (p for p in PHASES if p.in_contact):
        knots = schedule.phase_index == ph
        heading = schedule.heading[knots][0]
        for i in robot.rolling_contacts:
            rolled.append(float(np.ptp(feet[knots][:, i, :2] @ heading)))
    metrics = PlanMetrics(
        rise=apex - spec.stand_height, flight_rise=flight_rise, apex_height=apex,
        flight_time=sched.duration(Phase.FLIGHT),
        ballistic_flight_time=takeoff.flight_time(robot.g),
        peak_force=float(np.linalg.norm(forces, axis=2).max()),
        forward=float(final[0]), lateral=float(final[1]),
        yaw=float(arrays.euler[-1, 2]), takeoff_height=takeoff.height,
        max_abs_roll=float(np.abs(arrays.euler[:, 0]).max()),
        max_abs_pitch=float(np.abs(arrays.euler[:, 1]).max()),
        max_force_step=float(steps.max()) if steps.size else 0.0,
        max_wheel_travel=max(rolled) if rolled else 0.0)
    plan = JumpPlan(
        plan_id=f"{time.strftime('%Y%m%dT%H%M%S', time.gmtime())}-{uuid.uuid4().hex[:8]}",
        robot=PlanRobot.of_robot(robot), gravity=g_vec.copy(), dt=float(sched.dt(Phase.FLIGHT)),
        stand_height=float(spec.stand_height), t=t, position=arrays.position,
        euler=arrays.euler, velocity=arrays.velocity, omega=arrays.omega,
        acceleration=arrays.acceleration, omega_dot=arrays.omega_dot, forces=forces,
        in_contact=schedule.in_contact.copy(), foot_positions=feet,
        phase_index=schedule.phase_index.copy(), phases=phases, takeoff=takeoff,
        metrics=metrics, solver=solver_info, request=spec.to_request(),
        integration=arrays.integration)
    # The NLP's joint angles where it has them. The inverse kinematics of an SRB plan (about
    # 20 ms) is left to the outputs that carry joints (files, topics, libraries).
    return plan if arrays.joints is None else attach_joints(plan, robot, q=arrays.joints)
