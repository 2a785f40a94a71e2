"""Failure replay (`planners.rl.replay`): collision scenarios recorded by the batched
training env come back as new episodes with the configured probability, and no others."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from planners.rl.batched import make_batched_vec_env  # noqa: E402
from planners.rl.config import ObsConfig, PolicyConfig, PPOConfig, RewardConfig  # noqa: E402
from planners.rl.replay import FailureReplayMix  # noqa: E402
from planners.rl.train import train  # noqa: E402
from sh_gym.batched.mix import ScenarioMix  # noqa: E402
from sh_gym.scenarios.motion import ScenarioError  # noqa: E402

pytestmark = pytest.mark.rl
NAMES = ("Forest", "Clutter", "Window")
SHORT = {name: {"time_limit": 3.0} for name in NAMES}


def _draws(mix, seed, n):
    rng = np.random.default_rng(seed)
    return [mix.draw(rng) for _ in range(n)]


def test_without_replay_it_draws_as_a_scenario_mix():
    plain = _draws(ScenarioMix(NAMES, (2, 1, 1)), 3, 20)
    mix = FailureReplayMix(NAMES, (2, 1, 1))  # replay 0: records are kept but never drawn
    mix.record(0, plain[0][1])
    got = _draws(mix, 3, 20)
    assert [(k, s.obstacles) for k, s in got] == [(k, s.obstacles) for k, s in plain]


def test_recorded_scenarios_come_back_with_the_replay_probability():
    mix = FailureReplayMix(NAMES, replay=0.4, capacity=3)
    fresh = _draws(ScenarioMix(NAMES), 0, 5)
    for k, spec in fresh:
        mix.record(k, spec)
    assert len(mix) == 3  # the oldest two fell out
    kept = {id(s): k for k, s in fresh[2:]}
    draws = _draws(mix, 1, 2000)
    replayed = [(k, s) for k, s in draws if id(s) in kept]
    assert all(kept[id(s)] == k for k, s in replayed)  # with the scenario's own name index
    assert 0.36 < len(replayed) / len(draws) < 0.44
    assert not any(id(s) in {id(x) for _, x in fresh[:2]} for _, s in draws)
    # a curriculum stage keeps the records; the same seed gives the same draws
    staged = mix.with_weights((0, 1, 1))
    assert isinstance(staged, FailureReplayMix) and len(staged) == 3 and staged.replay == 0.4
    first, again = _draws(mix, 7, 50), _draws(mix, 7, 50)
    assert [(k, s.obstacles) for k, s in first] == [(k, s.obstacles) for k, s in again]


@pytest.mark.parametrize("kw", [{"replay": 1.0}, {"replay": -0.1}, {"capacity": 0}])
def test_bad_replay_settings_are_refused(kw):
    with pytest.raises(ScenarioError, match="FailureReplayMix"):
        FailureReplayMix(NAMES, **kw)
    with pytest.raises(IndexError):
        FailureReplayMix(NAMES).record(3, _draws(ScenarioMix(NAMES), 0, 1)[0][1])


def test_the_training_env_records_collisions_only_and_replays_them():
    """Worlds flown straight ahead collide in Forest and Clutter; each recorded scenario is
    one whose episode the stats report as a collision, and later episodes re-fly them."""
    venv = make_batched_vec_env(NAMES, 8, ObsConfig(), RewardConfig(), SHORT, failure_replay=0.5)
    mix = venv.vec.scenario_mix
    assert isinstance(mix, FailureReplayMix) and mix.replay == 0.5
    venv.seed(0)
    venv.reset()
    act = np.tile(np.float32([1.0, 0.0, 0.0]), (8, 1))
    collided, ended, replays = [], [], 0
    for _ in range(250):
        specs = list(venv.vec.specs)
        _, _, dones, infos = venv.step(act)
        for i in np.flatnonzero(dones):
            (collided if infos[i]["episode_stats"]["collision"] else ended).append(specs[i])
            replays += any(venv.vec.specs[i] is s for _, s in mix._buffer)
    venv.close()
    recorded = [s for _, s in mix._buffer]
    assert collided and ended and len(recorded) == min(len(collided), mix.capacity)
    assert all(any(s is c for c in collided) for s in recorded)
    clean = [e for e in ended if not any(e is c for c in collided)]
    assert not any(any(s is e for s in recorded) for e in clean)
    assert replays > 0


def test_failure_replay_reaches_the_run_and_its_jsons(tmp_path):
    tiny = PPOConfig(n_steps=16, batch_size=64, n_epochs=1, policy=PolicyConfig(net_arch=(16,)))
    kw = dict(n_envs=4, backend="batched", eval_freq=10_000, n_eval_seeds=1,
              checkpoint_freq=64, progress=False, env_kwargs=SHORT)  # fmt: skip
    run = tmp_path / "replay"
    train("ppo", NAMES, 64, run, tiny, failure_replay=0.25, **kw)
    assert json.loads((run / "run.json").read_text())["failure_replay"] == 0.25
    assert json.loads((run / "checkpoints/model_64.json").read_text())["failure_replay"] == 0.25
    with pytest.raises(ValueError, match="failure_replay"):
        train("ppo", NAMES, 128, run, tiny, **kw)  # a resume keeps its setting
    with pytest.raises(ValueError, match="backend='batched'"):
        train("ppo", NAMES, 64, tmp_path / "pb", tiny, failure_replay=0.25)
    with pytest.raises(ValueError, match=r"\[0, 1\)"):
        train("ppo", NAMES, 64, tmp_path / "bad", tiny, failure_replay=1.0, backend="batched")
