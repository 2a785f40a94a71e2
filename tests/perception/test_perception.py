"""The perception stage: one pass per step, one output object every consumer reads, and one
meaning of a non-finite ray (unknown) everywhere."""

import numpy as np

from planners.mpc.local_goal import ScanFreeDistances
from planners.perception import Perception, perceive_scan
from planners.sh import FitStatus, SHFreeSpace
from planners.sh_mpc import SHMPCPlanner
from sh_gym.contract import ray_known
from tests.mpc.test_planner import interface, lidar_dirs, observation, wall_ranges


def _spy(planner):
    """Record the context object each consumer of the step's perception output receives."""
    seen = []
    for owner, name in (
        (planner.sh_constraint, "numeric_parameters"),
        (planner.sh_constraint, "describe"),
        (planner, "_escape"),
        (planner, "_local_goal"),
    ):
        inner = getattr(owner, name)

        def wrapped(ctx, *args, _inner=inner, _name=name):
            seen.append((_name, ctx))
            return _inner(ctx, *args)

        setattr(owner, name, wrapped)
    return seen


def test_constraint_escape_and_local_goal_read_one_percept_from_one_fit():
    planner = SHMPCPlanner(interface())
    seen = _spy(planner)
    pos = np.array([0.0, 0.0, 1.0])
    for _ in range(3):
        seen.clear()
        fits = planner.sh_part.fits
        planner.predict(observation(pos, np.zeros(3), [6.0, 0.0, 1.0], wall_ranges(pos, 2.5)))
        assert planner.sh_part.fits == fits + 1  # one SH fit per step
        names = [n for n, _ in seen]
        assert names == ["numeric_parameters", "describe", "_escape", "_local_goal"]
        ctxs = {id(c) for _, c in seen}
        assert ctxs == {id(planner.last_percept)}  # the same object, all four
        assert planner.last_region is planner.last_percept.parts["sh"]
        assert planner.last_record.info["region_status"] == planner.last_region.status.value
    assert planner.perception.calls == 3


def test_escape_reads_the_same_percept_when_the_fit_is_infeasible():
    planner = SHMPCPlanner(interface())
    seen = _spy(planner)
    pos = np.array([0.0, 0.0, 1.0])
    planner.predict(observation(pos, np.zeros(3), [6.0, 0.0, 1.0], wall_ranges(pos, 0.15)))
    assert planner.last_region.status is FitStatus.INFEASIBLE
    assert [n for n, _ in seen] == ["numeric_parameters", "describe", "_escape"]
    assert {id(c) for _, c in seen} == {id(planner.last_percept)}
    assert planner.sh_part.fits == 1


def test_reset_clears_the_perception_state():
    planner = SHMPCPlanner(interface())
    pos = np.array([0.0, 0.0, 1.0])
    planner.predict(observation(pos, np.zeros(3), [6.0, 0.0, 1.0], wall_ranges(pos, 2.5)))
    assert planner.last_percept is not None and planner.last_region is not None
    planner.reset()
    assert planner.last_percept is None and planner.last_region is None


def test_a_part_reads_earlier_parts_and_names_must_be_distinct():
    class Count:
        def __init__(self, name):
            self.name, self.resets = name, 0

        def reset(self):
            self.resets += 1

        def __call__(self, percept):
            return len(percept.parts)

    a, b = Count("a"), Count("b")
    stage = Perception([a, b])
    pos = np.zeros(3)
    out = stage.perceive(
        observation(pos, np.zeros(3), [1, 0, 0], wall_ranges(pos, 3.0)), interface()
    )
    assert out.parts == {"a": 0, "b": 1}
    stage.reset()
    assert a.resets == b.resets == 1
    try:
        Perception([Count("a"), Count("a")])
    except ValueError as exc:
        assert "distinct" in str(exc)
    else:
        raise AssertionError("duplicate part names accepted")


# ---- one meaning of a non-finite ray: unknown ------------------------------------------


def _scan_with_unknown_rays():
    dirs = lidar_dirs()
    pos = np.array([0.0, 0.0, 1.0])
    ranges = wall_ranges(pos, 1.5).astype(float)
    bad = ranges.copy()
    idx = np.arange(0, len(bad), 7)
    bad[idx[0::3]] = np.nan
    bad[idx[1::3]] = np.inf
    bad[idx[2::3]] = -np.inf
    return dirs, ranges, bad, idx


def test_ray_known_is_finite_and_non_negative():
    r = np.array([0.0, 1.0, np.nan, np.inf, -np.inf, -0.5, 8.0])
    assert ray_known(r).tolist() == [True, True, False, False, False, False, True]


def test_sh_fit_drops_unknown_rays():
    dirs, _, bad, idx = _scan_with_unknown_rays()
    keep = np.setdiff1d(np.arange(len(bad)), idx)
    est = SHFreeSpace(order=4, radius=4.2, agent_radius=0.25)
    with_unknown = est.fit_directions(dirs, bad)
    without = SHFreeSpace(order=4, radius=4.2, agent_radius=0.25).fit_directions(
        dirs[keep], bad[keep]
    )
    assert with_unknown.n_invalid == len(idx) and with_unknown.status is FitStatus.DEGENERATE
    np.testing.assert_allclose(with_unknown.coefficients, without.coefficients, atol=1e-9)


def test_free_distances_are_zero_along_unknown_rays_and_unchanged_elsewhere():
    dirs, ranges, bad, idx = _scan_with_unknown_rays()
    scan = ScanFreeDistances(dirs, agent_radius=0.25, radius=4.2)
    _, free_bad = scan(bad)
    # an unknown ray adds no obstacle point: the other rays see what a no-hit ray gives them
    no_hit = bad.copy()
    no_hit[idx] = 8.0
    _, free_nohit = scan(no_hit)
    assert np.all(free_bad[idx] == 0.0) and np.all(free_nohit[idx] > 0.0)
    others = np.setdiff1d(np.arange(len(bad)), idx)
    np.testing.assert_array_equal(free_bad[others], free_nohit[others])


def test_perception_counts_unknown_rays_and_never_calls_them_hits():
    dirs, _, bad, idx = _scan_with_unknown_rays()
    obs = {"state": np.r_[np.zeros(9), 1.0, np.zeros(3)], "goal": np.ones(3), "lidar": bad}
    scan = perceive_scan(obs, interface())
    assert not scan["hits"][idx].any()
    out = Perception().perceive(obs, interface())
    assert out.n_unknown_rays == len(idx)
