"""JumpPlanner: builds the jump NLP once per schedule shape and re-solves it per request.

Layers: `dynamics` (model as casadi Functions) -> `formulation` (costs, constraint families)
-> `transcription` (seed or condensed decision vector) -> solver choice (here: IPOPT or
fatrop through casadi nlpsol). Everything a request changes - stand height, displacement,
yaw, take-off height and speed, dt, reference, contact points - is a parameter of the built
NLP, so a service only pays for construction once per schedule shape (numbers of push,
flight and landing knots).
"""

import collections
import time
import uuid

import casadi as ca
import numpy as np

from .dynamics import SrbModel
from .errors import ConfigError, SolverError
from .plan import JumpPlan
from .planner_config import FORMULATIONS, MODELS, SOLVERS
from .reference import make_schedule, reference_motion
from .spec import JumpSpec, max_rise
from .transcription import TRANSCRIPTIONS

_TIMEOUT_STATUS = ("Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded")


def solver_options(config, solver, equality):
    """Casadi nlpsol options for `solver` with the settings of `config` (PlannerConfig)."""
    common = {"expand": bool(config.expand), "print_time": False, "error_on_fail": False}
    if solver == "ipopt":
        return {**common, "ipopt": {
            "print_level": 0, "sb": "yes", "tol": config.tolerance,
            "constr_viol_tol": config.tolerance, "max_iter": config.max_iter,
            "max_wall_time": config.time_limit_s, "linear_solver": config.linear_solver,
            "hessian_approximation": "exact", "mu_strategy": "adaptive"}}
    # fatrop has no wall-clock option: the limit is checked after the solve (SolverError).
    return {**common, "structure_detection": "auto", "equality": list(equality),
            "fatrop": {"print_level": 0, "tolerance": config.tolerance,
                       "max_iter": config.fatrop_max_iter}}


class _BuiltNlp:
    """One transcription with its solver Function and the last solution (for warm starts)."""

    def __init__(self, model, config, solver, formulation, schedule, weights):
        t0 = time.perf_counter()
        self.transcription = TRANSCRIPTIONS[formulation](
            model, schedule.phase_index, schedule.in_contact, weights=weights)
        tr = self.transcription
        self.solver = ca.nlpsol(f"jump_{formulation}_{solver}", solver, tr.nlp,
                                solver_options(config, solver, tr.equality))
        self.setup_time_s = time.perf_counter() - t0
        self.last = None
        self._fallbacks = {}

    def fallback(self, config, solver):
        """The same NLP with another solver, built on first use."""
        if solver not in self._fallbacks:
            tr = self.transcription
            self._fallbacks[solver] = ca.nlpsol(f"jump_{tr.name}_{solver}", solver, tr.nlp,
                                                solver_options(config, solver, tr.equality))
        return self._fallbacks[solver]

    @property
    def n_variables(self):
        """Number of decision variables."""
        return int(self.transcription.w.shape[0])

    @property
    def n_constraints(self):
        """Number of constraint rows."""
        return int(self.transcription.g.shape[0])


class JumpPlanner:
    """Plans jumps for one robot; the NLP is built once and re-parameterised per request.

    solver: "ipopt" | "fatrop"; formulation: "seed" | "condensed"; model: "srb" | "xyz"
    (defaults from `config`). The NLP for the default jump's schedule is built in the
    constructor; other schedule shapes are built on first use and cached.
    """

    def __init__(self, robot, config, solver=None, formulation=None, model=None,
                 build_default=True):
        """Create the planner and build the NLP of the default vertical jump."""
        solver = config.solver if solver is None else solver
        formulation = config.formulation if formulation is None else formulation
        model = config.model if model is None else model
        if solver not in SOLVERS:
            raise ConfigError("solver", f"{solver!r} is not one of {', '.join(SOLVERS)}")
        if formulation not in FORMULATIONS:
            raise ConfigError("formulation", f"{formulation!r} is not one of "
                              f"{', '.join(FORMULATIONS)}")
        if model not in MODELS:
            raise ConfigError("model", f"{model!r} is not one of {', '.join(MODELS)}")
        self.config = config.with_(solver=solver, formulation=formulation, model=model)
        self.robot = robot
        self.solver_name, self.formulation, self.model_name = solver, formulation, model
        self.model = SrbModel(robot, attitude=(model == "srb"))
        self._built = collections.OrderedDict()  # least recently used first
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

    def prepare(self, spec):
        """Build (or fetch) the NLP for the schedule shape of `spec`; returns it.

        The cost weights are baked into the NLP as constants (faster solves than weights as
        parameters), so a request with other weights than the config's builds once more.
        """
        key = self._key(spec)
        if key in self._built:
            self._built.move_to_end(key)
            return self._built[key]
        # Each built NLP holds tens of MB of expanded functions: keep the recent ones only.
        while len(self._built) >= self.config.max_built_nlps:
            self._built.popitem(last=False)
        schedule = make_schedule(self.robot, spec)
        self._built[key] = _BuiltNlp(self.model, self.config, self.solver_name,
                                     self.formulation, schedule, spec.weights)
        return self._built[key]

    @staticmethod
    def _key(spec):
        return spec.shape, spec.weights.as_tuple()

    @property
    def built_shapes(self):
        """Schedule shapes with a built NLP."""
        return tuple(key[0] for key in self._built)

    def setup_time_s(self, spec=None):
        """Construction time of the NLP for `spec` (default jump if None) [s]."""
        return self.prepare(spec or self.default_spec()).setup_time_s

    @staticmethod
    def _status(solver_fn):
        """(status name, iterations, success, timed out) of the last call of `solver_fn`."""
        stats = solver_fn.stats()
        status = stats.get("return_status", "unknown")
        if not isinstance(status, str):  # fatrop reports an int flag; use casadi's name
            status = str(stats.get("unified_return_status", status))
        return (status, int(stats.get("iter_count", -1)), bool(stats.get("success", False)),
                status in _TIMEOUT_STATUS)

    def solve(self, spec, warm_start=None, repeat=1):
        """Solve `spec` (a JumpSpec) and return a JumpPlan.

        warm_start: start from the previous solution of the same NLP (config default);
        repeat: solve that many times from the cold guess, timing each (the plan is the last).
        Raises SolverError when the solver fails or exceeds the time limit.
        """
        if not isinstance(spec, JumpSpec):
            raise TypeError("spec must be a JumpSpec (use JumpSpec.create)")
        built_before = self._key(spec) in self._built
        nlp = self.prepare(spec)
        tr = nlp.transcription
        schedule = make_schedule(self.robot, spec)
        reference = reference_motion(self.robot, spec, schedule)
        init = {"position": reference["position"][0], "euler": reference["euler"][0],
                "velocity": np.zeros(3), "omega": np.zeros(3)}
        params = tr.pack_params(spec, schedule, reference, init)
        cold = tr.pack_guess(reference)
        warm = self.config.warm_start if warm_start is None else warm_start
        args = {"p": params, "lbg": tr.lbg, "ubg": tr.ubg}
        times = []
        solver_fn, solver_name, fallback_from = nlp.solver, self.solver_name, None
        warm_used = False
        for _ in range(max(1, int(repeat))):
            if warm and nlp.last is not None and repeat <= 1:
                args.update(x0=nlp.last["x"], lam_g0=nlp.last["lam_g"])
                warm_used = True
            else:
                args.update(x0=cold)
                args.pop("lam_g0", None)
            t0 = time.perf_counter()
            sol = solver_fn(**args)
            times.append(time.perf_counter() - t0)
            status, iterations, ok, timeout = self._status(solver_fn)
            if not ok and self.config.fallback_solver and solver_name != \
                    self.config.fallback_solver:
                # fatrop has no globalisation as robust as IPOPT's restoration phase; the same
                # NLP is handed to the fallback solver instead of failing the request.
                fallback_from = solver_name
                solver_name = self.config.fallback_solver
                solver_fn = nlp.fallback(self.config, solver_name)
                args.update(x0=cold)
                args.pop("lam_g0", None)
                t0 = time.perf_counter()
                sol = solver_fn(**args)
                times[-1] += time.perf_counter() - t0
                status, iterations, ok, timeout = self._status(solver_fn)
            if not ok:
                break
        timeout = timeout or times[-1] > self.config.time_limit_s
        if not ok or timeout:
            nlp.last = None
            hint = ""
            if spec.height > 0.8 * max_rise(self.robot):
                hint = (f"; the rise is close to the bound {max_rise(self.robot):.3f} m: a "
                        "longer push_duration or a lower stand_height helps")
            raise SolverError(
                f"{solver_name} did not solve the jump NLP ({self.formulation}, "
                f"N={spec.n_knots}): status {status} after {iterations} iterations in "
                f"{times[-1]:.3f} s" + (f" (time limit {self.config.time_limit_s} s)"
                                         if timeout else "") + hint,
                status=status, timeout=timeout, iterations=iterations)
        nlp.last = {"x": np.array(sol["x"]).ravel(), "lam_g": np.array(sol["lam_g"]).ravel()}
        arrays = {k: np.array(v) for k, v in
                  zip(tr.extract.name_out(), tr.extract(sol["x"], params))}
        solver_info = {
            "name": solver_name, "fallback_from": fallback_from, "formulation": self.formulation,
            "model": self.model_name, "status": status, "success": True,
            "iterations": iterations, "solve_time_s": times[-1],
            "setup_time_s": 0.0 if built_before else nlp.setup_time_s,
            "nlp_setup_time_s": nlp.setup_time_s, "solve_times_s": times,
            "warm_start": warm_used, "cost": float(sol["f"]), "n_variables": nlp.n_variables,
            "n_constraints": nlp.n_constraints}
        return _make_plan(self.robot, spec, schedule, arrays, solver_info)


def _make_plan(robot, spec, schedule, arrays, solver_info):
    n, c, dt = spec.n_knots, robot.n_contacts, spec.dt
    t = np.arange(n + 1) * dt
    forces = arrays["forces"].reshape(n, c, 3)
    k_to = schedule.takeoff_knot
    g_vec = robot.gravity_vector
    v_takeoff = arrays["velocity"][k_to] + 0.5 * dt * g_vec
    z_takeoff = float(arrays["position"][k_to, 2])
    flight_rise = float(max(v_takeoff[2], 0.0) ** 2 / (2 * robot.g))
    apex = z_takeoff + flight_rise
    t_p, t_f = spec.n_push * dt, spec.n_flight * dt
    phases = [{"name": "push", "t_start": 0.0, "t_end": t_p},
              {"name": "flight", "t_start": t_p, "t_end": t_p + t_f},
              {"name": "landing", "t_start": t_p + t_f, "t_end": n * dt}]
    final = arrays["position"][-1]
    metrics = {
        "rise": apex - spec.stand_height, "flight_rise": flight_rise, "apex_height": apex,
        "apex_over_stand": apex - spec.stand_height,
        "flight_time": t_f, "ballistic_flight_time": 2 * max(v_takeoff[2], 0.0) / robot.g,
        "peak_force": float(np.linalg.norm(forces, axis=2).max()),
        "forward": float(final[0]), "lateral": float(final[1]),
        "yaw": float(arrays["euler"][-1, 2]), "takeoff_height": z_takeoff}
    takeoff = {"knot": int(k_to), "time": float(t[k_to]),
               "position": arrays["position"][k_to].tolist(), "velocity": v_takeoff.tolist()}
    return JumpPlan(
        plan_id=f"{time.strftime('%Y%m%dT%H%M%S', time.gmtime())}-{uuid.uuid4().hex[:8]}",
        robot=robot.to_dict(), gravity=g_vec.copy(), dt=float(dt),
        stand_height=float(spec.stand_height), t=t, position=arrays["position"],
        euler=arrays["euler"], velocity=arrays["velocity"], omega=arrays["omega"],
        acceleration=arrays["acceleration"], omega_dot=arrays["omega_dot"], forces=forces,
        in_contact=schedule.in_contact.copy(), foot_positions=schedule.feet.copy(),
        phase_index=schedule.phase_index.copy(), phases=phases, takeoff=takeoff,
        metrics=metrics, solver=solver_info, request=spec.to_dict())
