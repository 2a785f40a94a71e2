"""The receding-horizon loop shared by every MPC planner (SH-MPC, ellipsoid baselines).

Each decision step, as a block diagram (each arrow plain data):

    observation -> perception (`planners.perception.Perception.perceive`: state, goal,
    world-aligned cloud, then every perception part once: SH region + status, free
    distances, ellipsoids) -> constraints + cost (each factory's numeric parameters and
    the local goal, pure functions of that one percept) -> solve (primary, then Ipopt)
    -> fallback (escape / plan tail / stop) -> action = ActionScaling.to_action(u_0)

Timed stages in the record: "preprocess" (the perception stage, less the guide), "guide"
(the guide part: map update and guide search, `planners.guide`, when guide.enabled), "fit"
(the factories' numeric parameters and the local goal), "solve".

The MPC problem and its solvers are built once in `__init__`; each step only
feeds numbers. `predict` has the stable-baselines3 signature and accepts single
or batched observations (one independent plan memory per batch row). Nothing in
the loop raises: an exception is recorded in `StepRecord.error` (type, message and
where) and the fallback's command is sent (the last checked plan, else braking).

The invariant (see `planners.mpc.problem` and `planners.mpc.fallback`): every accepted
plan is checked end to end, to rest, against the constraints of the step it was made
in; the command sent is always the first input of such a plan or of its re-checked
continuation, except where `info["fallback_checked"] == "none"`. The safety monitor
records, each step, how far inside the region of the previous step's command the drone
actually flew (`StepRecord.monitor_margin`, m; `monitor_violation` when outside).
"""

from __future__ import annotations

import dataclasses
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from planners.config import knob, section
from planners.guide import GuideConfig
from planners.guide.part import GuidePart
from planners.mpc import fallback as fallbacks
from planners.mpc.constraints import ConstraintFactory, StepContext
from planners.mpc.fallback import Fallback, Plan
from planners.mpc.local_goal import LocalGoalConfig
from planners.mpc.model import INPUT_DIM, LinearModel
from planners.mpc.monitor import region_margin
from planners.mpc.problem import MPCConfig, build_problem
from planners.mpc.solvers import MPCSolver, SolverConfig, SolverKind
from planners.perception import Perception, PerceptionPart
from planners.protocol import StepRecord as BaseStepRecord
from sh_gym.contract import POS, VEL

# False: compute the previous plan's samples every step, read or not (the path before issue 21,
# for benchmarks/fast_paths.py's "old"); the values planned with are the same either way.
_SKIP_UNREAD_SAMPLES = True


@dataclass(frozen=True)
class MarginsConfig:
    """Clearances (m) shared by a planner's parts: one knob each (a config section).

    safety: extra clearance added to the agent radius where free space is eroded (the SH
    fit; the local goal's free distances). constraint: plans keep this far inside the
    free region's boundary (the SH constraint's shrink) and the goal counts as inside the
    measured free space only if this much short of it (the local goal). bounds: kept
    inside the env's bounds beyond the agent radius (`BoundsConstraint`). fallback: when
    the fallback re-checks a plan's continuation replayed from the measured state, it
    accepts violations up to this much: the replay may use that much of the plan margins
    (constraint, bounds), which are there for model error, and stays inside the region.
    """

    safety: float = knob(0.05, "m", "extra erosion beyond the agent radius")
    constraint: float = knob(0.05, "m", "plans keep this far inside the region's boundary")
    bounds: float = knob(0.05, "m", "clearance from the env's bounds beyond the agent radius")
    fallback: float = knob(0.04, "m", "share of the plan margins a re-checked replay may use")

    def __post_init__(self) -> None:
        for name in ("safety", "constraint", "bounds", "fallback"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"margins.{name} must be >= 0 m, got {v!r}")


@dataclass(frozen=True)
class MPCPlannerConfig:
    """Settings common to every MPC planner, as sections (subclass it to add a constraint's).

    mpc: horizon, steps, weights, input bound (`MPCConfig`). solver: primary solver and its
    fallbacks (`SolverConfig`). local_goal: the lidar local goal (`LocalGoalConfig`).
    margins: the shared clearances (`MarginsConfig`). respect_bounds: keep every sample
    inside the env's bounds shrunk by the agent radius plus margins.bounds. keep_records:
    keep at most this many step records (oldest dropped). guide: the voxel map and guide
    path that pick the local goal when guide.enabled (`planners.guide.GuideConfig`; needs
    local_goal.enabled). See `planners.describe(name)` for every field with its unit,
    default and doc.
    """

    mpc: MPCConfig = section(MPCConfig, "model-predictive control problem")
    solver: SolverConfig = section(SolverConfig, "NLP solver and its fallbacks")
    local_goal: LocalGoalConfig = section(LocalGoalConfig, "lidar local goal of the cost")
    margins: MarginsConfig = section(MarginsConfig, "shared clearances")
    respect_bounds: bool = knob(True, "-", "keep every sample inside the env's bounds")
    keep_records: int = knob(100_000, "", "keep at most this many step records")
    guide: GuideConfig = section(GuideConfig, "voxel map and guide path (local goal)")

    def __post_init__(self) -> None:
        if int(self.keep_records) != self.keep_records or self.keep_records < 1:
            raise ValueError(f"keep_records must be a positive integer, got {self.keep_records!r}")
        if self.guide.enabled and not self.local_goal.enabled:
            raise ValueError("guide.enabled needs local_goal.enabled (the guide sets it)")

    @property
    def horizon(self) -> float:
        """Prediction horizon (s), `mpc.horizon`."""
        return self.mpc.horizon

    def mpc_config(self) -> MPCConfig:
        """`mpc`, with the multiple-shooting layout when the solver is fatrop."""
        if self.solver.kind is SolverKind.FATROP:
            return dataclasses.replace(self.mpc, formulation="multiple-shooting")
        return self.mpc

    def solver_config(self) -> SolverConfig:
        return self.solver


@dataclass(kw_only=True)
class StepRecord(BaseStepRecord):
    """What happened in one MPC decision step. Times in ms; command in m/s (world).

    A `planners.protocol.StepRecord` (success, fallback, status, error: what the harness
    reads; `timings_ms()` = preprocess_ms, fit_ms, solve_ms, total_ms), plus:

    solver: the primary solver's name; status: its return status (then the
    fallback solver's, after " | "); success: a solver solution was used;
    fallback: `Fallback` value; violation: constraint violation of the used
    solution (or plan tail); plan: (M, 3) world positions of the plan used
    (None on stop); info: the factories' `describe()` (e.g. region status), and with the
    guide its reason, timings and the local goal's source. guide_ms: the guide part's map
    update and search (0 without the guide; not in preprocess_ms).
    cpu_ms: the same stages ("preprocess", "guide", "fit", "solve", "total") in this
    thread's CPU time (ms; `time.thread_time`), robust to other processes' load
    where the wall-clock `*_ms` fields are not.
    error (the base record's): "" or, when the step raised, "Type: message at
    file:line in function" (the command is then the fallback's).
    monitor_margin (the base record's, m): how far inside the region that certified the
    previous step's command the drone is now (the flown position, this step's
    measurement; NaN when that command had no region: the first step, an escape, an
    unchecked stop); monitor_violation: that margin is negative (`planners.mpc.monitor`).
    """

    step: int
    time: float
    solver: str
    iterations: int
    violation: float
    command: np.ndarray
    preprocess_ms: float = 0.0
    fit_ms: float = 0.0
    solve_ms: float = 0.0
    guide_ms: float = 0.0
    total_ms: float = 0.0
    plan: np.ndarray | None = None
    info: dict = field(default_factory=dict)
    cpu_ms: dict = field(default_factory=dict)

    def timings_ms(self) -> dict[str, float]:
        return {
            "preprocess_ms": self.preprocess_ms,
            "guide_ms": self.guide_ms,
            "fit_ms": self.fit_ms,
            "solve_ms": self.solve_ms,
            "total_ms": self.total_ms,
        }

    def extra_timings_ms(self) -> dict[str, float]:
        """The stages' CPU times as "cpu_<stage>_ms", and the "*_ms" numbers of `info`
        (the constraint factories' own, e.g. "sh_erosion_ms", "sh_fit_cpu_ms")."""
        out = {f"cpu_{k}_ms": float(v) for k, v in self.cpu_ms.items()}
        out.update({k: float(v) for k, v in self.info.items() if _is_ms(k, v)})
        return out

    def as_dict(self) -> dict:
        d = asdict(self)
        d["command"] = self.command.tolist()
        d["plan"] = None if self.plan is None else self.plan.tolist()
        return d


def _is_ms(key: str, value: Any) -> bool:
    return (
        key.endswith("_ms")
        and isinstance(value, (int, float, np.integer, np.floating))
        and not isinstance(value, bool)
    )


@dataclass
class _Memory:
    """Per-env state across steps: last accepted plan and solver duals."""

    step: int = 0
    plan: Plan | None = None
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None
    certified: np.ndarray | None = None  # parameters of the region behind the last command


class RecedingHorizonPlanner:
    """An MPC policy over the env's `PlannerInterface` with the given constraint factories.

    interface_provider: a callable returning the env's current `PlannerInterface` (e.g.
    `env.unwrapped.planner_interface`), re-read before every step, so per-episode data (the
    flight bounds, which differ between Corridor seeds; the oracle's obstacles, which move)
    is never that of the episode the planner was built in. None: keep `interface`. The
    lidar pattern, agent radius and closed-loop model the problem was built for are fixed.
    perception_parts: the perception stage's parts (`planners.perception`), run once per
    step before the factories; `perception` is the stage, `last_percept` its latest output.
    """

    def __init__(
        self,
        interface: Any,
        config: MPCPlannerConfig,
        factories: Sequence[ConstraintFactory],
        interface_provider: Callable[[], Any] | None = None,
        perception_parts: Sequence[PerceptionPart] = (),
    ) -> None:
        self.interface = interface
        parts = list(perception_parts)
        self.guide_part = None
        if config.guide.enabled:
            self.guide_part = GuidePart(
                float(interface.agent_radius),
                config.guide,
                config.margins.bounds,
                config.margins.safety,
            )
            parts.append(self.guide_part)
        self.perception = Perception(parts)
        self.last_percept = None
        self._provider = interface_provider
        self.config = config
        self.factories = tuple(factories)
        mpc = config.mpc_config()
        cl = interface.closed_loop
        self.model = LinearModel.evenly_sampled(cl.k, cl.tau, mpc.dt, mpc.n_intermediate)
        self.v_max = float(interface.action_scaling.v_max)
        self.problem = build_problem(self.model, mpc, self.factories, self.v_max, cl.limits)
        self.solver = MPCSolver(self.problem, config.solver_config())
        # Factories that can say their rows are vacuous this step (`vacuous(params)`, e.g.
        # no moving track held): such steps solve the problem built without them.
        self._droppable = tuple(
            i for i, f in enumerate(self.factories) if callable(getattr(f, "vacuous", None))
        )
        if self._droppable and config.solver_config().drop_vacuous:
            kept = [f for i, f in enumerate(self.factories) if i not in self._droppable]
            reduced = build_problem(self.model, mpc, kept, self.v_max, cl.limits)
            self.solver.attach_reduced(reduced, *self.problem.kept_indices(self._droppable))
        # The last plan's samples (StepContext.previous_positions) only where something reads
        # them: a small numpy rollout per step that SH-MPC's parts and factories never use.
        self._reads_previous = any(
            getattr(x, "reads_previous_positions", False) for x in (*self.factories, *parts)
        )
        self.records: list[StepRecord] = []
        self.last_record: StepRecord | None = None
        self._memories: dict[int, _Memory] = {}

    # ---- SB3 policy API -------------------------------------------------------------
    def reset(self) -> None:
        """Forget plans, warm starts, records and perception state (call at episode start);
        the solver switches to its compiled functions here once they are built."""
        self.solver.refresh()
        self.perception.reset()
        self.last_percept = None
        self._memories.clear()
        self.records.clear()
        self.last_record = None

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """Action(s) in [-1, 1]^4 for one observation dict or a batch of them."""
        if self._provider is not None:
            self.interface = self._provider()
        batched = np.asarray(observation["state"]).ndim == 2
        if not batched:
            if episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0]):
                self._memories.pop(0, None)
                if not self._memories:  # no other env's episode runs on: a solver switch is safe
                    self.solver.refresh()
                if self.guide_part is not None:  # the map is per episode
                    self.guide_part.reset()
            return self._act(0, observation), state
        n = np.asarray(observation["state"]).shape[0]
        starts = np.zeros(n, bool) if episode_start is None else np.asarray(episode_start, bool)
        actions = []
        for i in range(n):  # one env per row; SB3 evaluation usually has n = 1
            if starts.reshape(-1)[i]:
                self._memories.pop(i, None)
            actions.append(self._act(i, {k: np.asarray(v)[i] for k, v in observation.items()}))
        return np.stack(actions), state

    # ---- one step ----------------------------------------------------------------
    def _act(self, index: int, obs: dict) -> np.ndarray:
        mem = self._memories.setdefault(index, _Memory())
        t_now = mem.step * float(self.interface.decision_dt)
        t0 = time.perf_counter()
        c0 = time.thread_time()
        rec = StepRecord(
            step=mem.step,
            time=t_now,
            solver=self.config.solver.kind.value,
            status="",
            success=False,
            iterations=-1,
            fallback="",
            violation=np.inf,
            command=np.zeros(3),
        )
        certified, mem.certified = mem.certified, None
        try:
            self._monitor(certified, obs, rec)
            u = self._plan(mem, obs, t_now, rec, t0, c0)
            if not np.all(np.isfinite(u)):
                raise FloatingPointError(f"non-finite command {u!r}")
        except Exception as exc:  # never raise in the control loop: record it, fly safe
            rec.error = describe_exception(exc)
            rec.status += f" | exception: {rec.error}"
            rec.success = False
            u = self._safe_command(mem, obs, t_now, rec)
        rec.command = np.asarray(u, dtype=float)
        rec.total_ms = 1e3 * (time.perf_counter() - t0)
        rec.cpu_ms["total"] = 1e3 * (time.thread_time() - c0)
        mem.step += 1
        self.last_record = rec
        self.records.append(rec)
        if len(self.records) > self.config.keep_records:
            del self.records[0]
        return self.interface.action_scaling.to_action(u, 0.0)

    def _monitor(self, certified, obs: dict, rec: StepRecord) -> None:
        """The safety monitor: margin of the flown position in the last command's region."""
        if certified is None:
            return
        pos = np.asarray(obs["state"], dtype=float)[POS]
        margin = region_margin(self.factories, self.problem.factory_slices, certified, pos)
        if margin is not None:
            rec.monitor_margin = float(margin)
            rec.monitor_violation = bool(margin < 0.0)

    def _safe_command(self, mem: _Memory, obs: dict, t_now: float, rec: StepRecord):
        """After an exception: the fallback's command from the current state (the last
        checked plan, else braking); zero if even that fails."""
        mem.lam_x = mem.lam_g = None
        try:
            s = np.asarray(obs["state"], dtype=float)
            x0 = np.concatenate([s[POS], s[VEL]])
            u = self._fallback(mem, x0, None, t_now, rec)
            if np.all(np.isfinite(u)):
                return u
        except Exception as exc:
            rec.error += f"; fallback: {describe_exception(exc)}"
        rec.fallback, rec.plan = Fallback.STOP.value, None
        rec.info["fallback_checked"] = "none"
        mem.plan, mem.certified = None, None
        return np.zeros(INPUT_DIM)

    def _plan(self, mem: _Memory, obs: dict, t_now: float, rec: StepRecord, t0: float, c0: float):
        pr, cfg = self.problem, self.problem.config
        # Perception: state, goal, cloud, then every part once (one output object).
        s = np.asarray(obs["state"], dtype=float)
        x0 = np.concatenate([s[POS], s[VEL]])
        goal = np.asarray(obs["goal"], dtype=float) + x0[:3]
        guess = self._guess(mem, x0, goal, t_now)
        prev = None
        if self._reads_previous or not _SKIP_UNREAD_SAMPLES:
            prev = self.problem.sample_positions(x0, guess)
        ctx = self.perception.perceive(obs, self.interface, prev, t_now)
        self.last_percept = ctx
        # Unknown (NaN/inf) rays, counted for every planner's record (sh_gym.contract).
        rec.info["lidar_n_nonfinite"] = ctx.n_unknown_rays
        rec.info["perception_ms"] = dict(self.perception.last_part_ms)  # per part, wall clock
        t1, c1 = time.perf_counter(), time.thread_time()
        rec.preprocess_ms, rec.cpu_ms["preprocess"] = 1e3 * (t1 - t0), 1e3 * (c1 - c0)
        if self.guide_part is not None:
            g = ctx.parts[self.guide_part.name]
            rec.guide_ms, rec.cpu_ms["guide"] = g.map_ms + g.search_ms, g.cpu_ms
            rec.preprocess_ms -= rec.guide_ms
            rec.cpu_ms["preprocess"] -= g.cpu_ms
            rec.info.update(
                guide_map_ms=g.map_ms,
                guide_search_ms=g.search_ms,
                guide_replanned=g.replanned,
                guide_reason=g.reason,
                guide_path_points=int(g.path.shape[0]),
            )
        # Constraints: each factory's numbers for this step, from the percept alone.
        thetas = [f.numeric_parameters(ctx) for f in self.factories]
        for f in self.factories:
            rec.info.update(f.describe(ctx))
        escape = self._escape(ctx, rec)
        if escape is not None:  # no admissible region: a planner-specific move, no solve
            t2, c2 = time.perf_counter(), time.thread_time()
            rec.fit_ms, rec.cpu_ms["fit"] = 1e3 * (t2 - t1), 1e3 * (c2 - c1)
            rec.cpu_ms["solve"] = 0.0
            mem.plan = mem.certified = None
            mem.lam_x = mem.lam_g = None
            rec.status, rec.success, rec.plan = "skipped", False, None
            escape = np.asarray(escape, dtype=float)
            rec.fallback = (Fallback.ESCAPE if np.any(escape) else Fallback.STOP).value
            rec.violation = np.inf
            return escape
        goal = self._local_goal(ctx, rec)
        rec.info["local_goal"] = goal.tolist()
        p = pr.parameters(x0, goal, thetas)
        t2, c2 = time.perf_counter(), time.thread_time()
        rec.fit_ms, rec.cpu_ms["fit"] = 1e3 * (t2 - t1), 1e3 * (c2 - c1)
        # Solve (without the vacuous factories' rows where every droppable one is vacuous).
        reduced = False
        if self.solver.reduced is not None:
            reduced = all(self.factories[i].vacuous(thetas[i]) for i in self._droppable)
            rec.info["solve_reduced"] = reduced
        w0 = pr.initial_guess(x0, guess)
        attempts = self.solver.solve(p, w0, mem.lam_x, mem.lam_g, reduced=reduced)
        rec.solve_ms = 1e3 * (time.perf_counter() - t2)
        rec.cpu_ms["solve"] = 1e3 * (time.thread_time() - c2)
        rec.status = " | ".join(a.status for a in attempts)
        rec.iterations = attempts[0].iterations
        used = next((a for a in attempts if a.success), None)
        if used is not None:
            U = pr.inputs_array(used.w)
            mem.plan = Plan(U, cfg.dt, t_now, np.asarray(p, dtype=float))
            mem.certified = mem.plan.params
            if used is attempts[0]:
                mem.lam_x, mem.lam_g = used.lam_x, used.lam_g
                rec.fallback = Fallback.NONE.value
            elif used.solver.endswith("-retry"):
                mem.lam_x, mem.lam_g = used.lam_x, used.lam_g
                rec.fallback = Fallback.RETRY.value
            else:
                mem.lam_x = mem.lam_g = None
                rec.fallback = Fallback.IPOPT.value
            rec.success, rec.violation = True, used.violation
            if used.positions is not None:  # from the fused check (the same numbers)
                rec.plan = used.positions
            else:
                rec.plan = np.asarray(pr.positions_of(used.w, p)).T
            return U[0]
        mem.lam_x = mem.lam_g = None
        return self._fallback(mem, x0, p, t_now, rec)

    def _fallback(self, mem: _Memory, x0, p, t_now: float, rec: StepRecord) -> np.ndarray:
        """No solution this step: the last checked plan, re-checked (`fallback.choose`).
        p: this step's parameter vector (the newest region), or None if there is none."""
        tol = self.config.solver.tol + self.config.margins.fallback
        fresh = self._fresh_factories()
        choice = fallbacks.choose(mem.plan, self.problem, x0, t_now, p, tol, fresh)
        rec.fallback, rec.violation = choice.fallback, choice.violation
        rec.plan = choice.positions
        rec.info["fallback_checked"] = choice.checked
        mem.plan, mem.certified = choice.plan, choice.params
        return choice.command

    def _fresh_factories(self) -> tuple[str, ...]:
        """Names of the constraint factories whose parameters describe moving things this
        step: a fallback plan is checked against them as of now, never as of when it was
        planned (`fallback.choose`'s fresh). Default: none (a static world)."""
        return ()

    def _escape(self, ctx: StepContext, rec: StepRecord) -> np.ndarray | None:
        """A command (3,) m/s that replaces the solve this step, or None (solve as usual).

        A nonzero command is recorded as fallback "escape", a zero one as "stop".
        Reads the step's percept `ctx`; SH-MPC uses it to back out of an infeasible region.
        """
        return None

    def _local_goal(self, ctx: StepContext, rec: StepRecord | None = None) -> np.ndarray:
        """The goal the MPC's cost pulls towards this step (world, m); subclasses may
        replace a far or blocked goal by a local one. Default: the env's goal."""
        return ctx.goal

    def _guess(self, mem: _Memory, x0: np.ndarray, goal: np.ndarray, t_now: float) -> np.ndarray:
        """Warm start: the last plan shifted to now; cold: a gentle push towards the goal.

        A nonzero cold start keeps the samples off the region centre, where the SH
        direction is only regularised, not defined.
        """
        n = self.config.mpc.steps
        if mem.plan is not None:
            shifted = mem.plan.shifted_inputs(t_now, n)
            if np.any(np.abs(shifted) > 1e-6):  # a stop plan's zeros: start cold instead
                return shifted
        d = goal - x0[:3]
        dist = float(np.linalg.norm(d))
        u = 0.1 * self.v_max * (d / dist if dist > 1e-9 else np.array([1.0, 0.0, 0.0]))
        return np.tile(u, (n, 1))


def describe_exception(exc: BaseException) -> str:
    """ "Type: message at file:line in function" for the innermost frame of `exc`."""
    frames = traceback.extract_tb(exc.__traceback__)
    where = ""
    if frames:
        f = frames[-1]
        where = f" at {_short(f.filename)}:{f.lineno} in {f.name}"
    return f"{type(exc).__name__}: {exc}{where}"


def _short(path: str) -> str:
    """The path from the package root (planners/..., sh_gym/..., tests/...) where there is one."""
    parts = path.replace("\\", "/").split("/")
    for root in ("planners", "sh_gym", "evaluation", "tests"):
        if root in parts:
            return "/".join(parts[len(parts) - 1 - parts[::-1].index(root) :])
    return parts[-1]
