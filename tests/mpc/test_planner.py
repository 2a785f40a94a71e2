"""SH-MPC planner without a simulator: built once, records, fallbacks, SB3 call shapes."""

import numpy as np
import pytest

import planners
from planners.config import build_config
from planners.mpc.fallback import Fallback, Plan, replay
from planners.mpc.model import LinearModel
from planners.sh_mpc import SHMPCConfig, SHMPCPlanner
from sh_gym.contract import ActionScaling, ClosedLoopModel, LidarSpec, PlannerInterface

MAX_RANGE = 8.0


def lidar_dirs(n_az: int = 32, n_el: int = 9) -> np.ndarray:
    az, el = np.meshgrid(
        np.linspace(-np.pi, np.pi, n_az, endpoint=False), np.linspace(-1.2, 1.2, n_el)
    )
    az, el = az.ravel(), el.ravel()
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1)


def interface() -> PlannerInterface:
    return PlannerInterface(
        lidar=LidarSpec(lidar_dirs(), MAX_RANGE),
        agent_radius=0.2,
        action_scaling=ActionScaling(2.0, 1.0),
        closed_loop=ClosedLoopModel(1.0, 0.3),
        decision_dt=0.1,
        obstacles=(),
        goal_tolerance=0.3,
        bounds_min=(-20.0, -20.0, 0.0),
        bounds_max=(20.0, 20.0, 10.0),
    )


def observation(pos, vel, goal, ranges) -> dict:
    state = np.zeros(13, dtype=np.float32)
    state[0:3], state[3:6], state[9] = pos, vel, 1.0
    return {
        "state": state,
        "goal": (np.asarray(goal) - np.asarray(pos)).astype(np.float32),
        "lidar": np.asarray(ranges, dtype=np.float32),
    }


def wall_ranges(pos, x_wall: float) -> np.ndarray:
    """Ranges to a plane x = x_wall seen from pos (identity attitude)."""
    d = lidar_dirs()
    with np.errstate(divide="ignore"):
        t = (x_wall - pos[0]) / d[:, 0]
    return np.where((t > 0) & np.isfinite(t), np.minimum(t, MAX_RANGE), MAX_RANGE)


def test_solver_is_built_once_and_resolved(monkeypatch):
    planner = SHMPCPlanner(interface())
    import casadi

    def no_build(*args, **kwargs):
        raise AssertionError("nlpsol called after construction")

    monkeypatch.setattr(casadi, "nlpsol", no_build)
    monkeypatch.setattr(casadi, "Function", no_build)  # no per-step CasADi Function either
    lsq = planner.free_space.lsq
    fixed = (lsq.A, lsq.P, planner.free_space.tables.main.basis)
    pos, vel = np.array([0.0, 0.0, 1.0]), np.zeros(3)
    for _ in range(5):
        obs = observation(pos, vel, [6.0, 0.0, 1.0], wall_ranges(pos, 20.0))
        action, _ = planner.predict(obs)
        assert planner.last_record.fallback == Fallback.NONE.value, planner.last_record.status
        pos = pos + 0.1 * action[:3] * 2.0
    assert len(planner.records) == 5 and planner.solver.n_builds == 1
    # The fit's fixed matrices (sphere rows, normal matrix, ray basis) are built once too.
    pat = planner.free_space.tables.main
    assert all(a is b for a, b in zip(fixed, (lsq.A, lsq.P, pat.basis), strict=True))
    assert pat.ray_table is not None and all(len(r.cpu_ms) == 4 for r in planner.records)
    rec = planner.last_record
    assert rec.total_ms >= rec.solve_ms > 0 and rec.fit_ms > 0 and rec.preprocess_ms > 0
    assert rec.info["region_status"] == "ok"
    assert np.all(np.abs(action) <= 1.0) and action[0] > 0.9  # free space: full speed to goal


def test_wall_stops_the_plan_short_of_it():
    planner = SHMPCPlanner(interface())
    pos = np.array([0.0, 0.0, 1.0])
    obs = observation(pos, np.zeros(3), [6.0, 0.0, 1.0], wall_ranges(pos, 1.5))
    planner.predict(obs)
    plan = planner.last_record.plan
    assert planner.last_record.success
    assert np.max(plan[:, 0]) < 1.5 - 0.2 + 1e-3  # the centre stays an agent radius off


def test_iteration_limit_without_fallback_solver_stops_safely():
    planner = SHMPCPlanner(
        interface(),
        build_config(SHMPCConfig, {"solver.max_iter": 1, "solver.fallback_ipopt": False}),
    )
    pos = np.array([0.0, 0.0, 1.0])
    obs = observation(pos, np.zeros(3), [6.0, 3.0, 1.0], wall_ranges(pos, 1.5))
    action, _ = planner.predict(obs)
    rec = planner.last_record
    assert not rec.success and rec.fallback == Fallback.STOP.value
    assert np.all(np.isfinite(action)) and np.allclose(action, 0.0)


def test_iteration_limit_falls_back_to_ipopt():
    planner = SHMPCPlanner(
        interface(),
        build_config(SHMPCConfig, {"solver.max_iter": 1, "solver.fallback_ipopt": True}),
    )
    pos = np.array([0.0, 0.0, 1.0])
    planner.predict(observation(pos, np.zeros(3), [6.0, 3.0, 1.0], wall_ranges(pos, 1.5)))
    rec = planner.last_record
    assert rec.fallback == Fallback.IPOPT.value and rec.success, rec.status
    assert " | " in rec.status  # both attempts are reported


def test_plan_tail_then_stop_when_region_shrinks():
    planner = SHMPCPlanner(interface(), build_config(SHMPCConfig, {"solver.fallback_ipopt": False}))
    pos = np.array([0.0, 0.0, 1.0])
    far = wall_ranges(pos, 20.0)
    planner.predict(observation(pos, np.zeros(3), [6.0, 0.0, 1.0], far))
    plan = planner._memories[0].plan
    # The solver now fails every time; the same free space still admits the old plan's tail.
    failing = planner.solver.solve

    def fail(*args, **kwargs):
        out = failing(*args, **kwargs)
        for a in out:
            a.success = False
        return out

    planner.solver.solve = fail
    action, _ = planner.predict(observation(pos, np.zeros(3), [6.0, 0.0, 1.0], far))
    rec = planner.last_record
    assert rec.fallback == Fallback.PLAN_TAIL.value
    assert np.allclose(rec.command, plan.input_at(0.1))
    # An intrusion (everything 0.1 m away, less than the agent radius): infeasible region.
    action, _ = planner.predict(
        observation(pos, np.zeros(3), [6.0, 0.0, 1.0], np.full(len(far), 0.1))
    )
    rec = planner.last_record
    assert rec.fallback == Fallback.STOP.value and rec.info["region_status"] == "infeasible"
    assert np.all(np.isfinite(action)) and np.allclose(action, 0.0)


def test_garbage_observation_never_raises():
    planner = SHMPCPlanner(interface())
    obs = observation(np.zeros(3), np.zeros(3), [1.0, 0, 0], np.full(len(lidar_dirs()), np.nan))
    obs["state"][0] = np.nan
    action, _ = planner.predict(obs)
    assert np.all(np.isfinite(action)) and planner.last_record.fallback == Fallback.STOP.value


def test_batched_predict_and_registry():
    env = type(
        "Env", (), {"unwrapped": type("U", (), {"planner_interface": lambda self: interface()})()}
    )()
    planner = planners.make("sh-mpc", env, mpc={"steps": 4}, **{"solver.kind": "sqp"})
    pos = np.array([0.0, 0.0, 1.0])
    obs = observation(pos, np.zeros(3), [6.0, 0.0, 1.0], wall_ranges(pos, 20.0))
    batch = {k: v[None] for k, v in obs.items()}
    actions, state = planner.predict(batch, None, np.array([True]), True)
    assert actions.shape == (1, 4) and state is None
    with pytest.raises(ValueError, match="sh-mpc"):
        planners.make("nope", env)
    with pytest.raises(ValueError, match="sh.order"):
        build_config(SHMPCConfig, {"sh.order": -1})


def test_replay_matches_rollout_when_aligned():
    model = LinearModel.evenly_sampled(1.0, 0.3, 0.5, 3)
    rng = np.random.default_rng(1)
    U, x0 = rng.normal(size=(4, 3)), rng.normal(size=6)
    plan = Plan(U, 0.5, 1.0)
    got = replay(plan, 1.0, 0.3, x0, 1.0, model.sample_times(4))
    assert np.allclose(got, model.sample_positions(x0, U))
    # After the plan ends the tail is a stop: zero command.
    assert np.allclose(plan.input_at(3.01), 0.0)


def test_shifted_inputs_take_the_input_active_at_each_new_step():
    U = np.arange(12.0).reshape(4, 3)
    plan = Plan(U, 0.1, 2.0)
    # one period later: steps 1, 2, 3, then the last input repeated
    assert np.array_equal(plan.shifted_inputs(2.1, 5), U[[1, 2, 3, 3, 3]])
    # before the plan started: its first input; mid-step: the step holding t
    assert np.array_equal(plan.shifted_inputs(1.5, 2), U[[0, 0]])
    assert np.array_equal(plan.shifted_inputs(2.25, 3), U[[2, 3, 3]])
    # exactly the numpy expression (floor, clip) at times on and off the grid
    for t in 2.0 + 0.1 * np.arange(-3, 8) + np.array([0.0, 1e-12, -1e-12, 0.05])[:, None]:
        for ti in np.ravel(t):
            ref = np.floor((ti - plan.t_plan) / plan.dt + np.arange(6) + 1e-9).astype(int)
            assert np.array_equal(plan.shifted_inputs(float(ti), 6), U[np.clip(ref, 0, 3)])


@pytest.mark.parametrize("drop_vacuous", [True, False])
def test_primary_solver_stuck_failing_is_rebuilt(drop_vacuous):
    overrides = {"solver.rebuild_after": 3, "solver.drop_vacuous": drop_vacuous}
    planner = SHMPCPlanner(interface(), build_config(SHMPCConfig, overrides))
    pos = np.array([0.0, 0.0, 1.0])
    obs = observation(pos, np.zeros(3), [6.0, 0.0, 1.0], wall_ranges(pos, 20.0))
    # no moving track: the steps solve on the reduced solver where there is one
    solver = planner.solver.reduced if drop_vacuous else planner.solver
    assert solver is not None
    broken = solver.primary
    solver.primary = lambda **kw: (_ for _ in ()).throw(RuntimeError("stuck"))
    for _ in range(3):
        planner.predict(obs)
        rec = planner.last_record
        assert rec.success and rec.fallback in (Fallback.RETRY.value, Fallback.IPOPT.value)
    assert solver.n_builds == 2 and "primary rebuilt" in rec.status
    assert solver.primary is not broken
    planner.predict(obs)  # the rebuilt primary solves again
    assert planner.last_record.fallback == Fallback.NONE.value


def test_building_the_solver_prints_no_qpoases_banner(capfd):
    SHMPCPlanner(interface())
    print("still printing")
    out = capfd.readouterr().out
    assert "qpOASES" not in out and "still printing" in out


def test_solver_switches_only_at_episode_starts():
    """A compiled library finishing mid-episode is swapped in at the next episode start
    (`reset()` or `episode_start`), never between two steps of one episode."""
    planner = SHMPCPlanner(interface())
    calls = []
    refresh = planner.solver.refresh
    planner.solver.refresh = lambda: calls.append(planner.solver.n_builds) or refresh()
    pos = np.array([0.0, 0.0, 1.0])
    obs = observation(pos, np.zeros(3), [6.0, 0.0, 1.0], wall_ranges(pos, 20.0))
    for _ in range(3):
        planner.predict(obs)
    assert calls == []
    planner.reset()
    planner.predict(obs, episode_start=np.array([True]))
    planner.predict(obs, episode_start=np.array([False]))
    assert len(calls) == 2
