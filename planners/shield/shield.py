"""`SHShield`: an SH safety shield around any policy (issue 20).

Each decision step, as a block diagram (each arrow plain data):

    observation -> policy (an SB3 model, a planner, or a callable obs -> action) -> a_p
    observation -> perception (`planners.perception.Perception` with SH-MPC's own
        `SHRegionPart`: the SH free-space fit, drone-centred, world-aligned)
    -> constraints (SH-MPC's `SHConstraint` and `BoundsConstraint`, numeric parameters)
    -> projection (`planners.shield.projection`: the command nearest the policy's whose
       held-then-braking motion stays in the region at every sample)
    -> fallback (no region: escape as SH-MPC; no feasible command: the last shielded
       command's continuation, i.e. braking, re-checked by `planners.mpc.fallback.choose`)
    -> action = [u / v_max, a_p yaw]

A command that already satisfies every constraint is passed on unchanged (bit for bit).
The yaw-rate component is never changed (the lidar is omnidirectional). Frames: world,
metres, seconds, m/s; actions in [-1, 1]^4 (`sh_gym.contract.ActionScaling`).

    shield = SHShield(planners.make("ppo", env), env)     # or planners.make("ppo+shield", env)
    action, _ = shield.predict(obs)
    shield.last_record.delta, shield.last_record.changed, shield.last_record.fallback
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planners.config import build_config
from planners.mpc import fallback as fallbacks
from planners.mpc.constraints import BoundsConstraint, box_exit_distance
from planners.mpc.fallback import Fallback, Plan
from planners.mpc.model import INPUT_DIM, LinearModel
from planners.mpc.monitor import region_margin
from planners.mpc.problem import MPCConfig, build_problem
from planners.mpc.sh_constraint import SHConstraint
from planners.perception import Perception
from planners.perception.sh import SHRegionPart
from planners.protocol import StepRecord
from planners.shield.config import ShieldConfig, ShieldError
from planners.shield.projection import CommandProjection
from sh_gym.contract import POS, VEL

ACTION_DIM = 4


@dataclass(kw_only=True)
class ShieldRecord(StepRecord):
    """One shielded step. The base record's success (the policy's command, or its
    projection, was sent), fallback (`planners.mpc.fallback.Fallback` value: "none",
    "plan-tail" / "stop" (braking, re-checked), "escape"), status (the projection's:
    "pass", "projected", "qp-infeasible", "max-iterations", "nonfinite", with "+relaxed" when
    rows braking already violated by at most margins.fallback were relaxed to braking's
    value and "+line-search" when the SQP's last iterate was pulled back towards braking;
    "skipped" when the fit had no region), error, monitor_margin / monitor_violation (how
    far inside the previous step's region the drone flew, m), plus:

    step: decision step in the episode. policy_action, action: (4,) in [-1, 1] before and
    after the shield. delta: |action - policy_action| (Euclidean, action units; x v_max
    for m/s). changed: delta > 0. iterations: QPs solved. region_status: the SH fit's
    `FitStatus` value. policy_ms, perception_ms, shield_ms (projection and fallback),
    total_ms: wall clock; cpu_ms: the same stages in this thread's CPU time (ms).
    """

    step: int = 0
    policy_action: np.ndarray = field(default_factory=lambda: np.zeros(ACTION_DIM))
    action: np.ndarray = field(default_factory=lambda: np.zeros(ACTION_DIM))
    delta: float = 0.0
    changed: bool = False
    iterations: int = 0
    region_status: str = ""
    policy_ms: float = 0.0
    perception_ms: float = 0.0
    shield_ms: float = 0.0
    total_ms: float = 0.0
    cpu_ms: dict = field(default_factory=dict)

    def timings_ms(self) -> dict[str, float]:
        return {
            "policy_ms": self.policy_ms,
            "perception_ms": self.perception_ms,
            "shield_ms": self.shield_ms,
            "total_ms": self.total_ms,
        }

    def extra_timings_ms(self) -> dict[str, float]:
        """The stages' CPU times as "cpu_<stage>_ms" ("policy", "perception", "shield")."""
        return {f"cpu_{k}_ms": float(v) for k, v in self.cpu_ms.items()}


@dataclass
class _Memory:
    step: int = 0
    plan: Plan | None = None  # the last sent command as a plan (held, then braking)
    certified: np.ndarray | None = None  # parameters of the region that certified it


def _policy_call(policy: Any) -> Callable[..., tuple[np.ndarray, Any]]:
    """`(obs, state, episode_start, deterministic) -> (action, state)` for any policy."""
    predict = getattr(policy, "predict", None)
    if callable(predict):
        return predict
    if callable(policy):
        return lambda obs, state, episode_start, deterministic: (policy(obs), state)
    raise ShieldError(
        "policy must have SB3's predict(obs, state, episode_start, deterministic) or be a "
        f"callable obs -> action; got {type(policy)}"
    )


class SHShield:
    """A `planners.Planner` that shields `policy` (see the module docstring).

    policy: an object with SB3's `predict` (an SB3 model trained on this env's Dict
    observation, a `planners` planner such as `planners.make("ppo", env)`), or a callable
    obs -> action (4,). env: the env (only `env.unwrapped.planner_interface()` is read, on
    a fresh env too, and again at every `reset()`). config: `ShieldConfig`, or None; dotted
    overrides (e.g. `**{"margins.safety": 0.1}`) are applied on top of it.
    `records`: this episode's `ShieldRecord`s; `last_record` the latest.
    """

    def __init__(
        self, policy: Any, env: Any, config: ShieldConfig | None = None, **overrides: Any
    ) -> None:
        from planners.sh import SHFreeSpace, radius_of_concern

        if config is not None and not isinstance(config, ShieldConfig):
            raise ShieldError(f"config must be a ShieldConfig or None, got {type(config)}")
        self.config = cfg = build_config(ShieldConfig, overrides, base=config)
        self.policy = policy
        self._call = _policy_call(policy)
        unwrapped = getattr(env, "unwrapped", env)
        provider = getattr(unwrapped, "planner_interface", None)
        if not callable(provider):
            raise ShieldError(
                f"env must be an sh_gym env (with planner_interface()), got {type(env)}"
            )
        action_type = getattr(unwrapped, "action_type", "velocity")
        if str(getattr(action_type, "value", action_type)) != "velocity":
            raise ShieldError(
                "the shield needs the velocity action space (action_type='velocity'; valid: "
                f"'velocity'), got action_type={getattr(action_type, 'value', action_type)!r}"
            )
        self._provider = provider
        self.interface = iface = provider()
        self.v_max = float(iface.action_scaling.v_max)
        r_agent = float(iface.agent_radius)
        radius = cfg.sh.region_radius
        if radius is None:
            radius = radius_of_concern(self.v_max, cfg.fit_horizon, r_agent)
        self.free_space = SHFreeSpace(
            order=cfg.sh.order,
            radius=radius,
            agent_radius=r_agent + cfg.margins.safety,
            **dict(cfg.sh.fit_options),
        )
        self.sh_part = SHRegionPart(self.free_space, iface.lidar.directions)
        self.perception = Perception([self.sh_part])
        factories: list[Any] = [
            SHConstraint(cfg.sh.order, eps=cfg.sh.eps, shrink=cfg.margins.constraint)
        ]
        self.bounds = BoundsConstraint(cfg.margins.bounds) if cfg.respect_bounds else None
        if self.bounds is not None:
            factories.append(self.bounds)
        self.factories = tuple(factories)
        self.dt = float(iface.decision_dt)
        hold = self.dt if cfg.hold is None else float(cfg.hold)
        mpc = MPCConfig(
            horizon=hold,
            steps=1,
            n_intermediate=cfg.n_intermediate,
            terminal=cfg.terminal,
            brake_samples=cfg.brake_samples,
            accel_scale=cfg.accel_scale,
        )
        cl = iface.closed_loop
        model = LinearModel.evenly_sampled(cl.k, cl.tau, hold, cfg.n_intermediate)
        limits = cl.limits if cfg.accel_scale is not None else None
        self.problem = build_problem(model, mpc, self.factories, self.v_max, limits)
        self.projection = CommandProjection(
            self.problem, cfg.max_iterations, cfg.backoff, relax=cfg.margins.fallback
        )
        self.records: list[ShieldRecord] = []
        self.last_record: ShieldRecord | None = None
        self._memories: dict[int, _Memory] = {}

    # ---- SB3 policy API ---------------------------------------------------------------
    def reset(self) -> None:
        """Forget the last command, records and perception state; re-read the env's
        interface (bounds change between episodes); reset the policy if it has `reset`."""
        self.interface = self._provider()
        self.perception.reset()
        self._memories.clear()
        self.records.clear()
        self.last_record = None
        reset = getattr(self.policy, "reset", None)
        if callable(reset):
            reset()

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """Shielded action(s) in [-1, 1]^4 for one observation dict or a batch of them."""
        t0, c0 = time.perf_counter(), time.thread_time()
        action, state = self._call(observation, state, episode_start, deterministic)
        t1, c1 = time.perf_counter(), time.thread_time()
        batched = np.asarray(observation["state"]).ndim == 2
        n = np.asarray(observation["state"]).shape[0] if batched else 1
        actions = np.asarray(action, dtype=np.float32).reshape(n, -1)
        if actions.shape[1] != ACTION_DIM:
            raise ShieldError(
                f"the policy's action must have {ACTION_DIM} components per observation "
                f"(velocity x, y, z and yaw rate in [-1, 1]), got shape {np.shape(action)}"
            )
        starts = np.zeros(n, bool) if episode_start is None else np.asarray(episode_start, bool)
        out = []
        for i in range(n):  # one env per row; SB3 evaluation usually has n = 1
            if starts.reshape(-1)[i]:
                self._memories.pop(i, None)
            obs_i = observation
            if batched:
                obs_i = {k: np.asarray(v)[i] for k, v in observation.items()}
            out.append(self._shield(i, obs_i, actions[i], (t1 - t0, c1 - c0)))
        shielded = np.stack(out)
        return (shielded if batched else shielded[0]), state

    def shield(self, observation: dict, action: np.ndarray, index: int = 0) -> np.ndarray:
        """The shielded version of `action` (4,) for one observation (the wrapper's call)."""
        a = np.asarray(action, dtype=np.float32).reshape(-1)
        if a.shape != (ACTION_DIM,):
            raise ShieldError(
                f"action must have {ACTION_DIM} components (velocity x, y, z and yaw rate in "
                f"[-1, 1]), got shape {np.shape(action)}"
            )
        return self._shield(index, observation, a, (0.0, 0.0))

    # ---- one step -------------------------------------------------------------------
    def _shield(self, index: int, obs: dict, a_p: np.ndarray, policy_time) -> np.ndarray:
        mem = self._memories.setdefault(index, _Memory())
        t_now = mem.step * self.dt
        t0, c0 = time.perf_counter(), time.thread_time()
        rec = ShieldRecord(step=mem.step, policy_action=a_p.copy(), fallback=Fallback.NONE.value)
        rec.policy_ms, rec.cpu_ms["policy"] = 1e3 * policy_time[0], 1e3 * policy_time[1]
        s = np.asarray(obs["state"], dtype=float)
        x0 = np.concatenate([s[POS], s[VEL]])
        if mem.certified is not None:
            self._monitor(mem.certified, x0, rec)
        ctx = self.perception.perceive(obs, self.interface, None, t_now)
        region = ctx.parts[self.sh_part.name]
        rec.region_status = str(getattr(region.status, "value", region.status))
        thetas = [f.numeric_parameters(ctx) for f in self.factories]
        p = self.problem.parameters(x0, ctx.goal, thetas)
        t1, c1 = time.perf_counter(), time.thread_time()
        rec.perception_ms, rec.cpu_ms["perception"] = 1e3 * (t1 - t0), 1e3 * (c1 - c0)
        u = self._command(mem, ctx, region, x0, p, a_p, t_now, rec)
        if rec.fallback == Fallback.NONE.value and rec.status in ("pass", "pass+relaxed"):
            a = a_p.copy()  # unchanged, bit for bit (the env clips |a| > 1 itself)
        else:
            a = a_p.copy()
            a[:3] = np.clip(u / self.v_max, -1.0, 1.0)
            if not np.isfinite(a[3]):
                a[3] = 0.0  # a non-finite yaw rate: hold the heading
        rec.action = a
        rec.delta = float(np.linalg.norm(a.astype(float) - a_p.astype(float)))
        rec.changed = rec.delta > 0.0
        t2, c2 = time.perf_counter(), time.thread_time()
        rec.shield_ms, rec.cpu_ms["shield"] = 1e3 * (t2 - t1), 1e3 * (c2 - c1)
        rec.total_ms = rec.policy_ms + 1e3 * (t2 - t0)
        rec.cpu_ms["total"] = rec.cpu_ms["policy"] + 1e3 * (c2 - c0)
        mem.step += 1
        self.records.append(rec)
        if len(self.records) > self.config.keep_records:
            del self.records[0]
        self.last_record = rec
        return a

    def _command(self, mem, ctx, region, x0, p, a_p, t_now, rec) -> np.ndarray:
        """The command (3,) m/s sent: the policy's, its projection, or the fallback's."""
        from planners.sh import FitStatus

        if region.status is FitStatus.INFEASIBLE:  # no region at the centre: back out
            rec.status, rec.success = "skipped", False
            mem.plan, mem.certified = None, None
            u = self._escape(ctx, region, x0)
            rec.fallback = (Fallback.ESCAPE if np.any(u) else Fallback.STOP).value
            return u
        u_ref = a_p[:3].astype(float) * self.v_max
        if not np.all(np.isfinite(a_p)):
            rec.error = f"the policy's action is not finite: {a_p.tolist()}"
        proj = self.projection.project(u_ref, p)
        rec.status, rec.iterations = proj.status, proj.iterations
        if proj.success:
            rec.success = True
            mem.plan = Plan(proj.u[None, :], self.problem.config.dt, t_now, p)
            mem.certified = p
            return proj.u
        rec.success = False
        tol = self.config.margins.fallback + 1e-9
        choice = fallbacks.choose(mem.plan, self.problem, x0, t_now, p, tol)
        rec.fallback = choice.fallback
        mem.plan, mem.certified = choice.plan, choice.params
        return np.asarray(choice.command, dtype=float)

    def _escape(self, ctx, region, x0) -> np.ndarray:
        """SH-MPC's escape from an INFEASIBLE fit: escape.speed along the measured direction
        that leaves every intruding point and the flight bounds (`SHFreeSpace.
        escape_direction`); zero (stop) if escape is off or none qualifies."""
        esc = self.config.escape
        if not esc.enabled or region.scan is None:
            return np.zeros(INPUT_DIM)
        limit = None
        if self.bounds is not None:
            lo, hi = self.bounds.box(self.interface)
            room = box_exit_distance(x0[:3], region.scan.directions, lo, hi)
            limit = room - esc.speed * float(self.interface.closed_loop.tau)
        direction, _ = self.free_space.escape_direction(region.scan, limit)
        if direction is None:
            return np.zeros(INPUT_DIM)
        return esc.speed * np.asarray(direction, dtype=float)

    def _monitor(self, certified: np.ndarray, x0: np.ndarray, rec: ShieldRecord) -> None:
        slices = self.problem.factory_slices
        margin = region_margin(self.factories, slices, certified, x0[:3])
        if margin is not None:
            rec.monitor_margin = float(margin)
            rec.monitor_violation = bool(margin < 0.0)

    def episode_summary(self) -> dict[str, float]:
        """This episode's shield statistics: steps, fraction of steps changed, mean and max
        delta (action units), fallbacks, and the shield's CPU ms (perception + projection +
        fallback) at p50 / p95."""
        recs = self.records
        if not recs:
            return {"steps": 0}
        d = np.array([r.delta for r in recs])
        cpu = np.array([r.cpu_ms["perception"] + r.cpu_ms["shield"] for r in recs])
        return {
            "steps": len(recs),
            "changed_fraction": float(np.mean(d > 0)),
            "delta_mean": float(d.mean()),
            "delta_max": float(d.max()),
            "fallbacks": int(sum(r.fell_back for r in recs)),
            "shield_cpu_ms_p50": float(np.percentile(cpu, 50)),
            "shield_cpu_ms_p95": float(np.percentile(cpu, 95)),
        }


def make_shielded(name: str) -> Callable[[Any, ShieldConfig | None], SHShield]:
    """A registry factory `(env, config) -> SHShield(planners.make(name, env), env, config)`."""

    def factory(env: Any, config: ShieldConfig | None = None) -> SHShield:
        import planners

        return SHShield(planners.make(name, env), env, config)

    factory.__name__ = f"make_{name}_shield"
    factory.__doc__ = f'The registered planner "{name}" behind an `SHShield` ("{name}+shield").'
    return factory


make_ppo_shield = make_shielded("ppo")
make_sac_shield = make_shielded("sac")
