"""run_episode's metrics against known answers, on a contract-following point env."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import planners
from evaluation.cli import main as cli_main
from evaluation.metrics import StuckRule
from evaluation.results_io import read_episodes
from evaluation.rollout import RolloutConfig, ScenarioRef, resolve_scenario, run_episode
from evaluation.sweep import episode_list, run_sweep
from sh_gym.scenarios.types import ScenarioError
from tests.evaluation.point_env import ENV_ID


class _Hover:
    def __init__(self, env):
        pass

    def reset(self):
        pass

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros(4, np.float32), state


class _Raiser(_Hover):
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        raise RuntimeError("solver blew up")


class _Recorded(_Hover):
    """Reports stage timings, a solver failure every 3rd step and a fallback every 5th."""

    def __init__(self, env):
        self.k = 0
        self.scaling = env.unwrapped.planner_interface().action_scaling

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.k += 1
        self.last_record = {
            "fit_ms": 1.0,
            "solve_ms": 2.0,
            "total_ms": 3.0,
            "status": "ok",
            "solver_failed": self.k % 3 == 0,
            "fallback": "brake" if self.k % 5 == 0 else None,
        }
        return self.scaling.to_action(obs["goal"]), state


for _name, _cls in (("test-hover", _Hover), ("test-raiser", _Raiser), ("test-rec", _Recorded)):
    if _name not in planners.registered():
        planners.register(_name, _cls)

EMPTY = ScenarioRef("Empty", ENV_ID, {})
BLOCKED = ScenarioRef("Blocked", ENV_ID, {"spheres": [((2.5, 0.0, 1.0), 0.5)]})


def test_goal_seeker_reaches_goal_with_known_time_and_length():
    r = run_episode(EMPTY, "goal-seeker", 0)
    assert r.success and not (r.collision or r.timeout or r.stuck) and r.error == ""
    # 4 m at 1 m/s, then the linear slowdown inside 1 m (d shrinks 10 % per step to 0.3 m)
    assert 4.9 < r.time_to_goal_s < 5.6 and r.steps == round(r.time_to_goal_s / 0.1)
    assert r.path_length_m == pytest.approx(4.7, abs=0.1)
    assert r.mean_speed_mps == pytest.approx(r.path_length_m / r.time_to_goal_s)
    assert r.min_clearance_m == 8.0
    assert 0 < r.plan_ms_p50 <= r.plan_ms_p95 <= r.plan_ms_max
    assert r.trajectory["pos"].shape == (r.steps + 1, 3)
    assert r.trajectory["plan_ms"].shape == (r.steps,)


def test_collision_is_recorded():
    r = run_episode(BLOCKED, "goal-seeker", 0)
    assert r.collision and not r.success and not r.timeout
    assert r.min_clearance_m < 0
    assert json.loads(str(r.trajectory["obstacles_json"]))[0]["type"] == "sphere"


def test_hovering_is_stuck_and_ends_the_episode():
    cfg = RolloutConfig(stuck=StuckRule(window_s=2.0, min_progress_m=0.1))
    r = run_episode(EMPTY, "test-hover", 0, cfg)
    assert r.stuck and not r.timeout and not r.success and r.steps == 20
    assert math.isnan(r.time_to_goal_s)


def test_time_limit_is_a_timeout():
    cfg = RolloutConfig(time_limit_s=1.0)
    r = run_episode(EMPTY, "goal-seeker", 0, cfg)
    assert r.timeout and not r.success and r.steps == 10


def test_last_record_stage_times_failures_fallbacks():
    r = run_episode(EMPTY, "test-rec", 0)
    assert r.success
    assert r.solver_failures == r.steps // 3 and r.fallbacks == r.steps // 5
    np.testing.assert_array_equal(r.trajectory["stage_solve_ms"], 2.0)
    assert "stage_status" not in r.trajectory


def test_same_seed_same_episode_other_seed_differs():
    a = run_episode(EMPTY, "goal-seeker", 3)
    b = run_episode(EMPTY, "goal-seeker", 3, RolloutConfig(reuse=False))
    c = run_episode(EMPTY, "goal-seeker", 4)
    np.testing.assert_array_equal(a.trajectory["pos"], b.trajectory["pos"])
    assert not np.array_equal(a.trajectory["pos"][0], c.trajectory["pos"][0])
    skip = {"plan_ms_p50", "plan_ms_p95", "plan_ms_max"}
    assert {k: v for k, v in a.row().items() if k not in skip} == {
        k: v for k, v in b.row().items() if k not in skip
    }


def test_planner_that_raises_is_a_failed_row_and_the_sweep_goes_on(tmp_path):
    eps = episode_list(["test-raiser", "goal-seeker"], [EMPTY], [0, 1])
    rep = run_sweep(eps, tmp_path, workers=0, progress=False)
    rows = {(r["planner"], r["seed"]): r for r in read_episodes(tmp_path / "episodes.csv")}
    assert rep.ran == 4 and rep.errors == 2
    for s in (0, 1):
        assert rows[("test-raiser", s)]["error"].startswith("RuntimeError: solver blew up")
        assert rows[("goal-seeker", s)]["success"] and rows[("goal-seeker", s)]["error"] == ""


def test_resolve_scenario_names_and_kwargs():
    ref = resolve_scenario("NarrowGap")
    assert (ref.label, ref.env_id, ref.kwargs) == ("NarrowGap", "ShGym/NarrowGap-v1", {})
    ref = resolve_scenario("NarrowGap:gap_width=0.8:box_width=1")
    assert ref.kwargs == {"gap_width": 0.8, "box_width": 1}
    assert resolve_scenario("ShGym/Forest-v1").env_id == "ShGym/Forest-v1"
    with pytest.raises(ValueError, match="key=value"):
        resolve_scenario("NarrowGap:oops")


GOOD = {
    "name": "two_boxes",
    "start": {"position": [0, -1.0, 1.5]},
    "goal": {"position": [12, -1.0, 1.5]},
    "obstacles": [{"type": "box", "center": [6, -1.6, 1.5], "half_extents": [0.5, 0.5, 1.5]}],
}


def test_scenario_files_validated_up_front(tmp_path):
    good = tmp_path / "good.json"
    good.write_text(json.dumps(GOOD))
    ref = resolve_scenario(str(good))
    assert ref.env_id == "ShGym/Scenario-v1" and ref.kwargs["scenario"] == GOOD
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**GOOD, "obstacles": [{"type": "box", "center": [1, 2]}]}))
    with pytest.raises(ScenarioError, match="bad.json"):
        resolve_scenario(str(bad))
    with pytest.raises(ScenarioError, match="does not exist"):
        resolve_scenario(str(tmp_path / "missing.json"))
    (tmp_path / "junk.json").write_text("{not json")
    with pytest.raises(ScenarioError, match="not valid JSON"):
        resolve_scenario(str(tmp_path / "junk.json"))


def test_cli_rejects_malformed_scenario_before_any_episode(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**GOOD, "goal": {"position": [1, 2]}}))
    out = tmp_path / "out"
    code = cli_main(
        [
            "bench",
            "--planners",
            "goal-seeker",
            "--scenarios",
            f"{EMPTY.env_id},{bad}",
            "--seeds",
            "0-1",
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "bad.json" in err and "goal" in err
    assert not out.exists()
    code = cli_main(["bench", "--planners", "nope", "--scenarios", "NarrowGap", "--out", str(out)])
    assert code == 2 and "registered: " in capsys.readouterr().err
