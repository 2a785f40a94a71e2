"""`Scene.set_world` (rows packed by `pack_spec`, slice assignments) fills exactly the arrays
the per-obstacle, per-field loop it replaced filled, for every built-in scenario."""

import numpy as np

from sh_gym.batched.scene import _MOTION, STATIC, Scene, pack_obstacle, pack_spec
from sh_gym.scenarios import make_scenario, scenario_names
from sh_gym.scenarios.types import Capsule, Motion, ScenarioSpec

NAMES = ("okind", "oc0", "oc", "orot", "osz", "obr", "omk", "omv", "omext", "n_obs")


def _reference_set_world(scene: Scene, i: int, spec: ScenarioSpec) -> None:
    """The loop `Scene.set_world` ran before issue 19's reset work."""
    obs = spec.obstacles
    if len(obs) > scene.capacity:
        scene._alloc(len(obs))
    scene.n_obs[i] = len(obs)
    scene.okind[i] = -1
    for m, o in enumerate(obs):
        kind, rot, size = pack_obstacle(o)
        scene.okind[i, m] = kind
        scene.oc0[i, m] = o.center
        scene.oc[i, m] = o.center
        scene.orot[i, m] = rot
        scene.osz[i, m] = size
        scene.obr[i, m] = o.bounding_radius()
        if o.motion is None:
            scene.omk[i, m] = STATIC
        else:
            scene.omk[i, m] = _MOTION[o.motion.kind]
            scene.omv[i, m] = o.motion.velocity
            scene.omext[i, m] = o.motion.extent


def _specs():
    for name in scenario_names():
        for seed in range(12):
            yield make_scenario(name, np.random.default_rng(seed))
    cap = Capsule((3.0, 0.5, 1.0), 0.2, 0.5, yaw=0.4, tilt=0.3,
                  motion=Motion((0.0, 0.4, 0.0), "bounce", 0.7))  # fmt: skip
    yield ScenarioSpec("capsule", (0.0, 0.0, 1.0), (6.0, 0.0, 1.0), (cap,))
    yield ScenarioSpec("empty", (0.0, 0.0, 1.0), (6.0, 0.0, 1.0), ())


def test_packed_arrays_equal_the_per_obstacle_loop_bit_for_bit():
    specs = list(_specs())
    new, ref = Scene(3), Scene(3)
    for k, spec in enumerate(specs):  # worlds reused: stale slots must match too
        i = k % 3
        new.set_world(i, spec, pack_spec(spec) if k % 2 else None)
        _reference_set_world(ref, i, spec)
        assert new.capacity == ref.capacity
        for name in NAMES:
            a, b = getattr(new, name), getattr(ref, name)
            assert a.dtype == b.dtype and np.array_equal(a, b), (spec.name, name)
