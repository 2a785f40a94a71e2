"""A tiny training run saves, resumes, exports and reloads with a matching `predict`."""

from __future__ import annotations

import csv
import json

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from planners.rl.config import PolicyConfig, PPOConfig, SACConfig  # noqa: E402
from planners.rl.export import export_checkpoint  # noqa: E402
from planners.rl.loading import load_policy  # noqa: E402
from planners.rl.train import train  # noqa: E402
from planners.rl.wrappers import scenario_id  # noqa: E402

pytestmark = pytest.mark.rl
SMALL = PolicyConfig(net_arch=(32, 32))
SCENARIO = "Forest"  # the real env (PyBullet); a few thousand steps take seconds


def curve_rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def rollout_obs(n=8, seed=0):
    import sh_gym  # noqa: F401

    env = gym.make(scenario_id(SCENARIO))
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(n - 1):
        obs, *_ = env.step(env.action_space.sample())
        out.append(obs)
    return env, out


def test_sac_trains_resumes_exports_and_reloads(tmp_path):
    cfg = SACConfig(learning_starts=200, batch_size=64, buffer_size=5_000, policy=SMALL)
    run = tmp_path / "sac"
    kw = dict(n_envs=2, eval_freq=600, n_eval_seeds=2, checkpoint_freq=600, progress=False)
    model = train("sac", [SCENARIO], 1200, run, cfg, **kw)
    assert model.num_timesteps >= 1200
    assert (run / "last_model.zip").exists() and (run / "last_replay_buffer.pkl").exists()
    assert (run / "best" / "best_model.zip").exists()
    rows = curve_rows(run / "curve.csv")
    assert [int(r["timesteps"]) for r in rows] == [600, 1200]
    # resume: same command, larger total; steps and the curve continue
    model2 = train("sac", [SCENARIO], 1800, run, cfg, **kw)
    assert 1800 <= model2.num_timesteps < 1900
    assert model2.replay_buffer.size() * 2 >= 1700  # the buffer came back with the model
    rows = curve_rows(run / "curve.csv")
    assert [int(r["timesteps"]) for r in rows] == [600, 1200, 1800]
    state = json.loads((run / "run.json").read_text())
    assert state["sessions"] == 2 and state["timesteps"] == model2.num_timesteps
    with pytest.raises(ValueError, match="different config"):
        train("sac", [SCENARIO], 2000, run, SACConfig(), **kw)

    path = export_checkpoint(run, which="last", dest=tmp_path / "ship")
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["algorithm"] == "sac" and meta["steps"] == model2.num_timesteps
    assert {"config", "training_time_s", "seed", "git_commit"} <= set(meta)
    env, observations = rollout_obs()
    planner = load_policy("sac", env, path)
    for obs in observations:
        mine, _ = planner.predict(obs, deterministic=True)
        ref, _ = model2.predict(planner.encoder(obs), deterministic=True)
        np.testing.assert_allclose(mine, planner.decoder(ref, obs), atol=1e-6)
        assert mine.shape == (4,) and env.action_space.contains(mine)
    batch = {k: np.stack([o[k] for o in observations]) for k in observations[0]}
    actions, _ = planner.predict(batch)
    assert actions.shape == (len(observations), 4)
    env.close()


def test_ppo_tiny_run_reloads(tmp_path):
    cfg = PPOConfig(n_steps=128, batch_size=64, n_epochs=2, policy=SMALL)
    run = tmp_path / "ppo"
    kw = dict(n_envs=2, eval_freq=512, n_eval_seeds=2, checkpoint_freq=512, progress=False)
    model = train("ppo", [SCENARIO], 1024, run, cfg, **kw)
    path = export_checkpoint(run, which="best", dest=tmp_path / "ship")
    env, observations = rollout_obs(4, seed=5)
    planner = load_policy("ppo", env, path)
    best = type(model).load(run / "best" / "best_model.zip", device="cpu")
    for obs in observations:
        mine, _ = planner.predict(obs)
        ref, _ = best.predict(planner.encoder(obs), deterministic=True)
        np.testing.assert_allclose(mine, planner.decoder(ref, obs), atol=1e-6)
    env.close()


def test_conv_extractor_trains(tmp_path):
    cfg = PPOConfig(n_steps=64, batch_size=64, n_epochs=1, policy=PolicyConfig("conv", (32,)))
    model = train("ppo", [SCENARIO], 128, tmp_path / "c", cfg, eval_freq=10_000, progress=False)
    assert type(model.policy.features_extractor).__name__ == "LidarConvExtractor"
