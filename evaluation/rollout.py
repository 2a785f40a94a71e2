"""One episode of one planner on one scenario: the only place an env and a planner meet.

    u = planner.predict(obs);  obs = env.step(u)

`run_episode(scenario, planner_name, seed, config) -> EpisodeResult` builds (or
reuses, per process) the env and the planner, resets the env with `seed` (which
makes the episode reproducible), flies until the env terminates or truncates, the
time limit passes, or the drone is stuck, and returns the metrics of
`evaluation.metrics` plus the per-step trajectory. Planning time is measured
around `predict` here, for every planner. The planner contract is
`planners.protocol`: a planner needs only `predict`; its `reset()` is called after each
`env.reset` if it has one, and its `last_record` (a `planners.protocol.StepRecord`, or
None) gives the stage timings (`timings_ms()`), solver failures (`solver_failed`),
fallbacks (`fell_back`) and status, when it has one.
"""

from __future__ import annotations

import json
import math
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.heap import release_free_heap
from evaluation.metrics import (
    EpisodeResult,
    StuckRule,
    path_length,
    plan_time_stats,
    stuck_step,
)
from planners.protocol import as_step_record

ENV_NAMESPACE = "ShGym"
FILE_ENV_ID = "ShGym/Scenario-v1"


@dataclass(frozen=True)
class ScenarioRef:
    """How to build a scenario's env: a label (used in results), a Gymnasium id, kwargs.

    Picklable plain data, so it can travel to worker processes and Ray nodes. A
    scenario file is carried as its parsed JSON dict (`kwargs["scenario"]`), so a
    remote node does not need the file; its label is the file's stem. `plugin` is the
    import path of a plug-in generator (`package.module:attr`), imported and
    registered in each worker before the env is built ("" for none).
    """

    label: str
    env_id: str
    kwargs: dict = field(default_factory=dict)
    plugin: str = ""

    def cache_key(self) -> str:
        return json.dumps([self.env_id, self.kwargs], sort_keys=True, default=str)


def _parse_literal(text: str) -> Any:
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    return text


def resolve_scenario(spec: str | dict | ScenarioRef) -> ScenarioRef:
    """Turn a scenario argument into a ScenarioRef, validating scenario files now.

    - "NarrowGap" -> ShGym/NarrowGap-v1; "NarrowGap:gap_width=0.8:box_width=1" adds kwargs.
    - "ShGym/NarrowGap-v1" (a full id) is used as is.
    - "path/to/file.json" -> ShGym/Scenario-v1 with the file's contents, labelled by
      the file's stem; a missing or malformed file raises
      `sh_gym.scenarios.types.ScenarioError` naming it.
    - a dict is a scenario in the file format.
    """
    if isinstance(spec, ScenarioRef):
        return spec
    if isinstance(spec, dict):
        _validate_scenario(spec, where="scenario dict")
        return ScenarioRef(str(spec.get("name", "scenario")), FILE_ENV_ID, {"scenario": spec})
    text = str(spec).strip()
    if text.lower().endswith(".json"):
        return _file_scenario(text)
    name, *options = text.split(":")
    kwargs = {}
    for opt in options:
        key, sep, value = opt.partition("=")
        if not sep or not key:
            raise ValueError(f"scenario option {opt!r} in {text!r} must be key=value")
        kwargs[key.strip()] = _parse_literal(value.strip())
    env_id = name if "/" in name else f"{ENV_NAMESPACE}/{name}-v1"
    return ScenarioRef(text, env_id, kwargs)


def _validate_scenario(source: str | dict, where: str) -> None:
    from sh_gym.scenarios import load_scenario

    load_scenario(source)  # raises ScenarioError naming the field (and file)


def _file_scenario(path_text: str) -> ScenarioRef:
    from sh_gym.scenarios.types import ScenarioError

    path = Path(path_text)
    if not path.is_file():
        raise ScenarioError(f"scenario file {path_text!r} does not exist")
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ScenarioError(f"scenario file {path_text!r} is not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ScenarioError(f"scenario file {path_text!r} must hold a JSON object")
    _validate_scenario(str(path), where=path_text)
    return ScenarioRef(path.stem, FILE_ENV_ID, {"scenario": data})


@dataclass(frozen=True)
class RolloutConfig:
    """Settings of one rollout.

    planner_config: keyword config passed to `planners.make(name, env, **config)`.
    time_limit_s: end the episode (as a timeout) after this much simulated time (s);
        None uses the env's own limit.
    stuck: the rule that flags (and by default ends) a frozen episode.
    render: collect `env.render()` frames (the env is built with render_mode="rgb_array")
        into `EpisodeResult.frames`, for videos; not for sweeps.
    reuse: keep the env and planner alive in this process for the next episode with
        the same scenario and planner (the planner's `reset()` is called between
        episodes, after `env.reset`); False builds both afresh every episode.
    """

    planner_config: dict = field(default_factory=dict)
    time_limit_s: float | None = None
    stuck: StuckRule = field(default_factory=StuckRule)
    reuse: bool = True
    render: bool = False

    def __post_init__(self) -> None:
        if self.time_limit_s is not None and not (self.time_limit_s > 0):
            raise ValueError(f"time_limit_s must be positive, got {self.time_limit_s!r}")
        if not isinstance(self.planner_config, dict):
            raise ValueError("planner_config must be a dict of keyword arguments")


# Per-process cache: (scenario, planner, config) -> (env, planner). Small, LRU.
_CACHE: OrderedDict[str, tuple[Any, Any]] = OrderedDict()
_CACHE_SIZE = 4


def _build(ref: ScenarioRef, planner_name: str, cfg: RolloutConfig) -> tuple[Any, Any]:
    import gymnasium as gym

    import planners
    import sh_gym  # noqa: F401  (registers the ShGym ids)

    extra = {"render_mode": "rgb_array"} if cfg.render else {}
    env = gym.make(ref.env_id, **ref.kwargs, **extra)
    try:
        # planners may be built on a fresh env (planner_interface() works before reset);
        # every episode starts with its own env.reset(seed=...)
        planner = planners.make(planner_name, env, **cfg.planner_config)
    except BaseException:
        env.close()
        raise
    return env, planner


def _close_pair(pair: tuple[Any, Any]) -> None:
    env, planner = pair
    close = getattr(planner, "close", None)
    if callable(close):
        close()
    env.close()
    del env, planner, pair
    # Else glibc keeps the freed world and solvers as RSS (evaluation/heap.py). What the
    # caller still references is released at the next close.
    release_free_heap()


def clear_cache() -> None:
    """Close every cached env (and planner) of this process."""
    while _CACHE:
        _close_pair(_CACHE.popitem(last=False)[1])


def _acquire(ref: ScenarioRef, planner_name: str, cfg: RolloutConfig) -> tuple[Any, Any]:
    if not cfg.reuse:
        return _build(ref, planner_name, cfg)
    key = json.dumps([ref.cache_key(), planner_name, cfg.planner_config, cfg.render], default=str)
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    pair = _build(ref, planner_name, cfg)
    _CACHE[key] = pair
    while len(_CACHE) > _CACHE_SIZE:
        _close_pair(_CACHE.popitem(last=False)[1])
    return pair


def _discard(pair: tuple[Any, Any]) -> None:
    for key, value in list(_CACHE.items()):
        if value is pair:
            del _CACHE[key]
    try:
        _close_pair(pair)
    except Exception:  # closing a broken env must not hide the original error
        pass


def obstacle_to_dict(obstacle: Any) -> dict[str, Any]:
    """A scenario obstacle (frozen dataclass) as a JSON-able dict with a "type" key."""
    from sh_gym.scenarios.primitives import obstacle_record

    return obstacle_record(obstacle)


def run_episode(
    env_id_or_scenario: str | dict | ScenarioRef,
    planner_name: str,
    seed: int,
    config: RolloutConfig | None = None,
) -> EpisodeResult:
    """Fly one episode; return its metrics and trajectory (see module docstring).

    Exceptions from the env or the planner propagate (the sweep turns them into a
    failed row); the env/planner pair they came from is discarded.
    """
    cfg = config or RolloutConfig()
    ref = resolve_scenario(env_id_or_scenario)
    pair = _acquire(ref, planner_name, cfg)
    try:
        result = _fly(pair, ref, planner_name, int(seed), cfg)
    except BaseException:
        _discard(pair)
        raise
    if not cfg.reuse:
        _close_pair(pair)
    return result


def _fly(pair, ref: ScenarioRef, planner_name: str, seed: int, cfg: RolloutConfig):
    from sh_gym.contract import POS, QUAT, VEL

    env, planner = pair
    obs, info = env.reset(seed=seed)
    reset = getattr(planner, "reset", None)
    if callable(reset):  # optional (planners.protocol)
        reset()
    seed_episode = getattr(planner, "seed_episode", None)
    if callable(seed_episode):  # planners with randomness of their own (evaluation.faults)
        seed_episode(seed)
    pi = env.unwrapped.planner_interface()
    dt = float(pi.decision_dt)
    max_steps = math.inf if cfg.time_limit_s is None else int(round(cfg.time_limit_s / dt))
    lag = int(math.ceil(cfg.stuck.window_s / dt))

    state0 = np.asarray(obs["state"], dtype=float)
    goal_world = state0[POS] + np.asarray(obs["goal"], dtype=float)
    states = [state0]
    dist = [float(np.linalg.norm(obs["goal"]))]
    best = [dist[0]]
    actions, clearance, plan_ms, stages, failed, fell_back = [], [], [], [], [], []
    status: list[str] = []
    margins: list[float] = []
    violations: list[bool] = []
    planner_errors: list[str] = []
    fault_active: list[bool] = []
    collision = terminated = truncated = stuck = capped = False
    success = False
    policy_state = None
    frames = [env.render()] if cfg.render else []
    step = 0
    while True:
        t0 = time.perf_counter()
        action, policy_state = planner.predict(
            obs, state=policy_state, episode_start=np.array([step == 0]), deterministic=True
        )
        plan_ms.append((time.perf_counter() - t0) * 1e3)
        rec = as_step_record(getattr(planner, "last_record", None))
        stages.append(_stage_times(rec))
        failed.append(rec.solver_failed)
        fell_back.append(rec.fell_back)
        status.append(str(rec.status))
        margins.append(float(rec.monitor_margin) if _num(rec.monitor_margin) else math.nan)
        violations.append(bool(rec.monitor_violation))
        planner_errors.append(str(rec.error or ""))
        rec_info = getattr(rec, "info", None)  # evaluation.faults marks its steps there
        fault_active.append(
            bool(rec_info.get("fault_active", False)) if isinstance(rec_info, dict) else False
        )
        obs, _reward, terminated, truncated, info = env.step(action)
        step += 1
        actions.append(np.asarray(action, dtype=float).ravel())
        states.append(np.asarray(obs["state"], dtype=float))
        clearance.append(float(info.get("min_clearance", math.nan)))
        dist.append(float(info.get("distance_to_goal", np.linalg.norm(obs["goal"]))))
        best.append(min(best[-1], dist[-1]))
        if cfg.render:
            frames.append(env.render())
        collision = collision or bool(info.get("collision", False))
        success = bool(info.get("is_success", False))
        if terminated or truncated:
            break
        if step >= lag and best[-1 - lag] - best[-1] < cfg.stuck.min_progress_m:
            stuck = True
            if cfg.stuck.stop_episode:
                break
        if step >= max_steps:
            capped = True
            break

    states_a = np.asarray(states)
    dist_a = np.asarray(dist)
    stuck = (stuck or stuck_step(dist_a, dt, cfg.stuck) is not None) and not (success or collision)
    p50, p95, pmax = plan_time_stats(np.asarray(plan_ms))
    length = path_length(states_a[:, POS])
    result = EpisodeResult(
        planner=planner_name,
        scenario=ref.label,
        seed=seed,
        success=success,
        collision=collision,
        timeout=(truncated or capped) and not (success or collision),
        stuck=stuck,
        steps=step,
        time_to_goal_s=step * dt if success else math.nan,
        path_length_m=length,
        min_clearance_m=float(np.nanmin(clearance)) if np.isfinite(clearance).any() else math.nan,
        mean_speed_mps=length / (step * dt) if step else math.nan,
        plan_ms_p50=p50,
        plan_ms_p95=p95,
        plan_ms_max=pmax,
        solver_failures=int(sum(failed)),
        fallbacks=int(sum(fell_back)),
        region_violations=int(sum(violations)),
        min_region_margin_m=float(np.nanmin(margins)) if np.isfinite(margins).any() else math.nan,
        error=_planner_error(planner_errors),
    )
    stage_names = sorted({k for s in stages for k in s})  # "stage_<name>", "extra_<name>"
    traj: dict[str, Any] = {
        "t": np.arange(step + 1) * dt,
        "pos": states_a[:, POS],
        "vel": states_a[:, VEL],
        "quat": states_a[:, QUAT],
        "action": np.asarray(actions).reshape(step, -1),
        "min_clearance": np.asarray(clearance),
        "distance_to_goal": dist_a,
        "plan_ms": np.asarray(plan_ms),
        "solver_failed": np.asarray(failed, dtype=bool),
        "fallback": np.asarray(fell_back, dtype=bool),
        "solver_status": np.asarray(status, dtype=str),
        "region_margin": np.asarray(margins, dtype=float),
        "region_violation": np.asarray(violations, dtype=bool),
        "planner_error": np.asarray(planner_errors, dtype=str),
        "fault_active": np.asarray(fault_active, dtype=bool),  # evaluation.faults
        "terminal_info_json": np.array(json.dumps(_plain(info), default=_json_default)),
        "goal": goal_world,
        "goal_tolerance": np.float64(pi.goal_tolerance),
        "agent_radius": np.float64(pi.agent_radius),
        "bounds_min": np.asarray(pi.bounds_min, dtype=float),
        "bounds_max": np.asarray(pi.bounds_max, dtype=float),
        "decision_dt": np.float64(dt),
        "obstacles_json": np.array(json.dumps([obstacle_to_dict(o) for o in pi.obstacles])),
        "meta_json": np.array(json.dumps(result.row(), default=_json_default)),
    }
    for name in stage_names:
        traj[name] = np.array([s.get(name, math.nan) for s in stages])
    result.trajectory = traj
    result.frames = frames
    return result


def _stage_times(rec: Any) -> dict[str, float]:
    """One step's times (ms) from a `planners.protocol.StepRecord`, by trajectory name:
    its stages (`timings_ms()`, wall clock) as `stage_<name>`, and its further timings
    (`extra_timings_ms()`: e.g. CPU times, the SH erosion and fit) as `extra_<name>`."""
    out = {f"stage_{k}": float(v) for k, v in rec.timings_ms().items() if _num(v)}
    out.update({f"extra_{k}": float(v) for k, v in rec.extra_timings_ms().items() if _num(v)})
    return out


def _planner_error(errors: list[str]) -> str:
    """The `error` column for exceptions the planner caught itself (its records' `error`):
    empty if none, else the first with its step and how many steps raised."""
    bad = [i for i, e in enumerate(errors) if e]
    if not bad:
        return ""
    return f"planner error at step {bad[0]} ({len(bad)} steps): {errors[bad[0]]}"


def _plain(info: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in info.items() if isinstance(v, (bool, int, float, str, np.generic))}


def _num(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.integer, np.floating, np.bool_)):
        return o.item()
    return str(o)
