"""Training on the batched backend: the vectorised stack equals the per-env one, and the
`sh-gym train --backend batched` recipe trains, checkpoints with JSONs, and resumes."""

from __future__ import annotations

import csv
import dataclasses
import json
import types

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import sh_gym  # noqa: E402, F401
from planners.rl.batched import (  # noqa: E402
    BatchedObservationEncoder,
    decode_actions,
    evaluate_batched,
    make_batched_vec_env,
)
from planners.rl.cli import train_main  # noqa: E402
from planners.rl.config import ObsConfig, PolicyConfig, PPOConfig, RewardConfig  # noqa: E402
from planners.rl.export import export_checkpoint  # noqa: E402
from planners.rl.loading import load_policy  # noqa: E402
from planners.rl.train import train  # noqa: E402
from planners.rl.wrappers import ActionDecoder, ObservationEncoder, scenario_id  # noqa: E402
from sh_gym.batched.mix import ScenarioMix  # noqa: E402
from sh_gym.batched.vector_env import DroneNavVectorEnv  # noqa: E402
from sh_gym.contract import ActionScaling  # noqa: E402

pytestmark = pytest.mark.rl
MIX = ["Forest", "NarrowGap", "Window"]
SHORT = {name: {"time_limit": 3.0} for name in MIX}  # s: short episodes keep the evals quick
TINY = PPOConfig(n_steps=16, batch_size=64, n_epochs=1, policy=PolicyConfig(net_arch=(32, 32)))


def flown_worlds(n=12, steps=30, seed=5):
    env = DroneNavVectorEnv(n, ScenarioMix(("Forest", "Window", "Clutter")),
                            autoreset_mode="same_step")  # fmt: skip
    raw, _ = env.reset(seed=seed)
    rng = np.random.default_rng(0)
    for _ in range(steps):
        raw, *_ = env.step(rng.uniform(-1, 1, (n, 4)))
    return env, raw


@pytest.mark.parametrize("scaling", ["linear", "log"])
def test_batched_encoder_and_decoder_equal_the_per_env_ones(scaling):
    cfg = ObsConfig(lidar_scaling=scaling)
    env, raw = flown_worlds()
    spec = env.lidar_spec
    lo, hi = env.world_bounds()
    batch = BatchedObservationEncoder(spec.directions, spec.max_range, env.v_max, cfg)(raw, lo, hi)
    actions = np.random.default_rng(1).uniform(-1, 1, (env.num_envs, 3))
    decoded = decode_actions(actions, raw["state"][:, 6:10])
    assert np.ptp(raw["state"][:, 6:10], axis=0).max() > 0.01  # attitudes differ
    for i in range(env.num_envs):
        iface = types.SimpleNamespace(lidar=spec, action_scaling=ActionScaling(env.v_max, 1.0),
                                      bounds_min=lo[i], bounds_max=hi[i])  # fmt: skip
        one = {k: v[i] for k, v in raw.items()}
        np.testing.assert_allclose(batch[i], ObservationEncoder(iface, cfg)(one), atol=1e-6)
        np.testing.assert_allclose(decoded[i], ActionDecoder()(actions[i], one), atol=1e-7)


def test_learning_vec_env_reward_and_episode_stats():
    """Shaped rewards sum to each episode's shaped_return; env rewards to its env_return;
    the terminal observation is encoded; success, collision and the scenario name are the
    finishing episode's."""
    reward = RewardConfig()
    venv = make_batched_vec_env(MIX, 8, ObsConfig(), reward, {"Forest": {"density": 0.3}})
    venv.seed(0)
    obs = venv.reset()
    # training worlds come from seeds >= 2**20, disjoint from the evaluation seeds
    ref = DroneNavVectorEnv(8, ScenarioMix(tuple(MIX), params={"Forest": {"density": 0.3}}))
    ref.reset(seed=2**20)
    assert [s.obstacles for s in ref.specs] == [s.obstacles for s in venv.vec.specs]
    assert obs.shape == (8, venv.observation_space.shape[0]) and obs.dtype == np.float32
    shaped, env_ret, episodes = np.zeros(8), np.zeros(8), []
    act = np.tile(np.float32([1.0, 0.0, 0.0]), (8, 1))  # straight ahead in the heading frame
    for _ in range(300):
        obs, rew, dones, infos = venv.step(act)
        assert venv.observation_space.contains(obs[0])
        shaped += rew
        env_ret += [info["env_reward"] for info in infos]
        for i in np.flatnonzero(dones):
            stats = infos[i]["episode_stats"]
            assert stats["scenario"] in MIX
            assert stats["shaped_return"] == pytest.approx(shaped[i], abs=1e-3)
            assert stats["env_return"] == pytest.approx(env_ret[i], abs=1e-6)
            assert infos[i]["terminal_observation"].shape == obs[i].shape
            if not stats["is_success"] and not infos[i]["TimeLimit.truncated"]:
                assert shaped[i] < -reward.failure_penalty + 10  # the failure penalty applied
            episodes.append(stats)
            shaped[i] = env_ret[i] = 0.0
    venv.close()
    assert len(episodes) >= 8 and any(e["collision"] for e in episodes)


def test_learning_vec_env_charges_the_closing_speed_per_world():
    """The same worlds with and without the closing term: rewards differ by
    closing * closeness * (clearance lost / 0.1 s)^2 from each world's own infos, with no
    charge on an episode's first step (worlds restart here)."""
    base = RewardConfig(proximity=0.0)
    venvs = [make_batched_vec_env(MIX, 6, ObsConfig(), c, SHORT)
             for c in (base, dataclasses.replace(base, closing=3.0))]  # fmt: skip
    for v in venvs:
        v.seed(3)
        v.reset()
    act = np.tile(np.float32([1.0, 0.0, 0.0]), (6, 1))
    prev, charged, restarts = np.full(6, np.inf), 0.0, 0
    for _ in range(60):
        (_, r0, dones, infos), (_, r1, *_) = [v.step(act) for v in venvs]
        c = np.array([info["min_clearance"] for info in infos])
        closeness = np.clip((0.5 - c) / 0.5, 0.0, 1.0)
        lost = np.where(np.isfinite(prev), np.maximum(prev - c, 0.0), 0.0)
        expected = 3.0 * closeness * (lost / 0.1) ** 2
        np.testing.assert_allclose(r0 - r1, expected, atol=1e-4)  # float32 rewards
        charged += expected.sum()
        restarts += int(dones.sum())
        prev = np.where(dones, np.inf, c)
    for v in venvs:
        v.close()
    assert charged > 1.0 and restarts > 0


def test_batched_evaluation_flies_each_pair_once():
    class Straight:
        def predict(self, x, deterministic=True):
            return np.tile(np.float32([1.0, 0.0, 0.0]), (len(x), 1)), None

    pairs = [("Forest", 100), ("NarrowGap", 100), ("Forest", 101)]
    rows = evaluate_batched(Straight(), pairs, ObsConfig())
    assert sorted((r["scenario"], r["seed"]) for r in rows) == sorted(pairs)
    assert all(r["length"] > 0 for r in rows)
    again = evaluate_batched(Straight(), pairs, ObsConfig())
    assert rows == again  # the same worlds for the same seeds


def curve(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_batched_recipe_trains_checkpoints_and_resumes(tmp_path):
    kw = dict(n_envs=8, backend="batched", eval_freq=128, n_eval_seeds=1, checkpoint_freq=128,
              progress=False, env_kwargs=SHORT)  # fmt: skip
    run = tmp_path / "killed"
    model = train("ppo", MIX, 256, run, TINY, **kw)
    assert model.num_timesteps == 256
    for stem in ("last_model", "checkpoints/model_128", "checkpoints/model_256", "best/best_model"):
        assert (run / f"{stem}.zip").exists(), stem
        meta = json.loads((run / f"{stem}.json").read_text())
        assert meta["algorithm"] == "ppo" and meta["backend"] == "batched"
        assert {"config", "steps", "training_time_s", "cpu_time_s", "seed", "eval_seeds",
                "git_commit", "scenarios"} <= set(meta)  # fmt: skip
    assert json.loads((run / "last_model.json").read_text())["steps"] == 256
    # resume from the command line, as a killed run is resumed: the same command again
    argv = ["--algo", "ppo", "--backend", "batched", "--n-envs", "8", "--scenarios", ",".join(MIX),
            "--timesteps", "512", "--out", str(run), "--eval-freq", "128", "--eval-seeds", "1",
            "--checkpoint-freq", "128", "--no-progress", "--env-kwargs", json.dumps(SHORT),
            "--config", json.dumps({"n_steps": 16, "batch_size": 64, "n_epochs": 1,
                                    "policy": {"net_arch": [32, 32]}})]  # fmt: skip
    assert train_main(argv) == 0
    state = json.loads((run / "run.json").read_text())
    assert state["timesteps"] == 512 and state["sessions"] == 2
    rows = curve(run / "curve.csv")
    assert [int(r["timesteps"]) for r in rows] == [128, 256, 384, 512]
    assert {"eval_Forest_success_rate", "train_NarrowGap_collision_rate", "cpu_time_s"} <= set(
        rows[0]
    )
    assert float(rows[-1]["wall_time_s"]) >= float(rows[1]["wall_time_s"])
    # an uninterrupted run to the same total reaches the same step count
    straight = train("ppo", MIX, 512, tmp_path / "straight", TINY, **kw)
    assert straight.num_timesteps == state["timesteps"]
    with pytest.raises(ValueError, match="pybullet"):
        train("ppo", MIX, 600, run, TINY, n_envs=8, progress=False)
    # shipped as today's checkpoints are, and loaded as a planner on the PyBullet env
    path = export_checkpoint(run, which="last", dest=tmp_path / "ship")
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["backend"] == "batched" and meta["steps"] == 512
    mid = export_checkpoint(run, which=256, dest=tmp_path / "ship256")
    assert json.loads(mid.with_suffix(".json").read_text())["steps"] == 256
    with pytest.raises(ValueError, match="which"):
        export_checkpoint(run, which="newest", dest=tmp_path / "bad")
    env = gym.make(scenario_id("Forest"))
    obs, _ = env.reset(seed=0)
    planner = load_policy("ppo", env, path)
    action, _ = planner.predict(obs)
    assert env.action_space.contains(action)
    env.close()


def test_curriculum_switches_the_weights(tmp_path):
    from planners.rl.batched_train import Curriculum

    kw = dict(n_envs=8, backend="batched", eval_freq=10_000, n_eval_seeds=1,
              checkpoint_freq=10_000, progress=False, env_kwargs=SHORT)  # fmt: skip
    stages = ((0, (1.0, 0.0, 0.0)), (128, (0.0, 0.0, 1.0)))
    run = tmp_path / "cur"
    train("ppo", MIX, 256, run, TINY, curriculum=stages, **kw)
    state = json.loads((run / "run.json").read_text())
    assert state["curriculum"] == [[0, [1.0, 0.0, 0.0]], [128, [0.0, 0.0, 1.0]]]
    venv = make_batched_vec_env(MIX, 4, ObsConfig(), RewardConfig(), SHORT)
    cb = Curriculum(venv, MIX, stages)
    cb.model = types.SimpleNamespace(num_timesteps=0)
    cb._on_training_start()
    assert venv.vec.scenario_mix.weights == (1.0, 0.0, 0.0)
    venv.seed(0)
    venv.reset()
    assert {s.name for s in venv.vec.specs} == {"Forest"}
    cb.model.num_timesteps = 130
    cb._on_step()
    assert venv.vec.scenario_mix.weights == (0.0, 0.0, 1.0)
    venv.close()
    with pytest.raises(ValueError, match="curriculum"):
        train("ppo", MIX, 256, tmp_path / "bad", TINY, curriculum=((5, (1, 0)),), **kw)
    with pytest.raises(ValueError, match="backend='batched'"):
        train("ppo", MIX, 256, tmp_path / "bad2", TINY, scenario_weights=(1, 1, 1))


def test_batched_sac_trains_saves_its_replay_buffer_and_resumes(tmp_path):
    """SAC on the batched vec env: several transitions per vec step into the replay buffer,
    time-outs kept apart from terminations, and a resume that reloads the buffer."""
    from stable_baselines3 import SAC

    from planners.rl.config import SACConfig

    cfg = SACConfig(learning_starts=64, batch_size=32, gradient_steps=2,
                    policy=PolicyConfig(net_arch=(32, 32)))  # fmt: skip
    kw = dict(n_envs=8, backend="batched", eval_freq=128, n_eval_seeds=1, checkpoint_freq=128,
              progress=False, env_kwargs=SHORT)  # fmt: skip
    run = tmp_path / "sac"
    model = train("sac", MIX, 256, run, cfg, **kw)
    assert model.num_timesteps == 256
    # 8 worlds x 32 vec steps; gradient_steps per vec step after learning_starts (64 steps)
    assert model.replay_buffer.size() == 32 and model.replay_buffer.n_envs == 8
    assert model._n_updates == 2 * (32 - 64 // 8)
    # 3 s episodes of 30 steps end by time-out inside these 32 vec steps; SB3 must see them
    # as time-outs (it bootstraps through a transition with done and timeout both set)
    done, timeout = model.replay_buffer.dones[:32] > 0, model.replay_buffer.timeouts[:32] > 0
    assert timeout.any() and not (timeout & ~done).any()
    assert (run / "last_replay_buffer.pkl").exists()
    meta = json.loads((run / "last_model.json").read_text())
    assert meta["algorithm"] == "sac" and meta["backend"] == "batched"
    assert meta["config"]["gradient_steps"] == 2
    resumed = train("sac", MIX, 512, run, cfg, **kw)
    assert resumed.num_timesteps == 512 and resumed.replay_buffer.size() == 64
    assert json.loads((run / "run.json").read_text())["sessions"] == 2
    assert [int(r["timesteps"]) for r in curve(run / "curve.csv")] == [128, 256, 384, 512]
    loaded = SAC.load(run / "last_model.zip", device="cpu")
    assert loaded.gradient_steps == 2 and loaded.num_timesteps == 512


def test_init_from_starts_a_new_run_from_a_checkpoint_and_a_resume_keeps_its_own(tmp_path):
    """--init-from: a new run starts with the checkpoint's weights (and SAC's entropy
    coefficient), an empty replay buffer and its config with --config's overrides; resuming
    that run loads its own last model, not the checkpoint again."""
    import torch
    from stable_baselines3 import SAC

    from planners.rl.config import SACConfig
    from planners.rl.train import RunSpec, TrainingRun, make_vec_env

    def same(a, b):
        sa, sb = a.policy.state_dict(), b.policy.state_dict()
        return (
            sa.keys() == sb.keys()
            and all(torch.equal(sa[k], sb[k]) for k in sa)
            and torch.equal(a.log_ent_coef, b.log_ent_coef)
        )

    cfg = SACConfig(learning_starts=32, batch_size=32, gradient_steps=2,
                    policy=PolicyConfig(net_arch=(32, 32)))  # fmt: skip
    kw = dict(n_envs=8, backend="batched", eval_freq=10_000, n_eval_seeds=1,
              checkpoint_freq=10_000, progress=False, env_kwargs=SHORT)  # fmt: skip
    src = train("sac", MIX, 128, tmp_path / "src", cfg, **kw)
    ckpt = tmp_path / "src" / "last_model.zip"
    argv = ["--algo", "sac", "--backend", "batched", "--n-envs", "8", "--scenarios", ",".join(MIX),
            "--timesteps", "64", "--out", str(tmp_path / "ft"), "--eval-freq", "10000",
            "--eval-seeds", "1", "--checkpoint-freq", "10000", "--no-progress",
            "--env-kwargs", json.dumps(SHORT), "--init-from", str(ckpt),
            "--config", json.dumps({"reward": {"failure_penalty": 30.0}})]  # fmt: skip
    spec = RunSpec("sac", tuple(MIX), 64, tmp_path / "fresh", init_from=ckpt, **kw)
    fresh = TrainingRun(spec)  # no cfg: the checkpoint's
    assert fresh.cfg == cfg and fresh.state["init_from"]["steps"] == 128
    model = fresh.build_model(make_vec_env(spec, fresh.cfg))
    assert same(model, src) and model.num_timesteps == 0 and model.replay_buffer.size() == 0
    assert train_main(argv) == 0
    state = json.loads((tmp_path / "ft" / "run.json").read_text())
    assert state["init_from"] == {"checkpoint": str(ckpt), "steps": 128,
                                  "git_commit": state["init_from"]["git_commit"]}  # fmt: skip
    assert state["config"]["reward"]["failure_penalty"] == 30.0
    assert state["config"]["gradient_steps"] == 2 and state["timesteps"] == 64
    meta = json.loads((tmp_path / "ft" / "last_model.json").read_text())
    assert meta["init_from"]["steps"] == 128
    tuned = SAC.load(tmp_path / "ft" / "last_model.zip", device="cpu")
    assert not same(tuned, src)  # it learned
    resume = RunSpec("sac", tuple(MIX), 128, tmp_path / "ft", init_from=ckpt, **kw)
    again = TrainingRun(resume).build_model(make_vec_env(resume, fresh.cfg))
    assert again.num_timesteps == 64 and same(again, tuned)


def test_contact_margin_reaches_the_training_worlds_and_the_jsons(tmp_path):
    kw = dict(n_envs=4, backend="batched", eval_freq=10_000, n_eval_seeds=1,
              checkpoint_freq=64, progress=False, env_kwargs=SHORT)  # fmt: skip
    run = tmp_path / "margin"
    train("ppo", MIX, 64, run, TINY, contact_margin=0.02, **kw)
    assert json.loads((run / "run.json").read_text())["contact_margin"] == 0.02
    assert json.loads((run / "checkpoints/model_64.json").read_text())["contact_margin"] == 0.02
    venv = make_batched_vec_env(MIX, 2, ObsConfig(), RewardConfig(), SHORT, contact_margin=0.02)
    assert venv.vec.contact_margin == 0.02
    venv.close()
    with pytest.raises(ValueError, match="contact_margin"):
        train("ppo", MIX, 128, run, TINY, **kw)  # a resume keeps its margin
    with pytest.raises(ValueError, match="backend='batched'"):
        train("ppo", MIX, 64, tmp_path / "pb", TINY, contact_margin=0.02)


def test_bounded_mean_ppo_keeps_its_mean_inside_the_bounds_and_starts_from_an_mlp_policy(
    tmp_path,
):
    """policy.bounded_mean: the Gaussian's mean is tanh(action_net), so even a huge output
    bias gives a mean inside (-1, 1) (SB3's MlpPolicy would put it at the bias); it starts
    from a plain MlpPolicy checkpoint (--init-from, same parameters), trains, saves and
    loads back as BoundedMeanPolicy; SAC refuses the option."""
    import torch
    from stable_baselines3 import PPO

    from planners.rl.config import SACConfig
    from planners.rl.policy import BoundedMeanPolicy
    from planners.rl.train import RunSpec, TrainingRun, make_vec_env

    kw = dict(n_envs=4, backend="batched", eval_freq=10_000, n_eval_seeds=1,
              checkpoint_freq=10_000, progress=False, env_kwargs=SHORT)  # fmt: skip
    train("ppo", MIX, 64, tmp_path / "plain", TINY, **kw)
    ckpt = tmp_path / "plain" / "last_model.zip"
    bounded = PPOConfig(n_steps=16, batch_size=64, n_epochs=1,
                        policy=PolicyConfig(net_arch=(32, 32), bounded_mean=True))  # fmt: skip
    spec = RunSpec("ppo", tuple(MIX), 64, tmp_path / "bm", init_from=ckpt, **kw)
    model = TrainingRun(spec, bounded).build_model(make_vec_env(spec, bounded))
    src = PPO.load(ckpt, device="cpu")
    assert isinstance(model.policy, BoundedMeanPolicy)
    assert all(
        torch.equal(v, src.policy.state_dict()[k]) for k, v in model.policy.state_dict().items()
    )
    dim = model.observation_space.shape[0]
    x = torch.as_tensor(np.random.default_rng(0).normal(size=(32, dim)), dtype=torch.float32)
    with torch.no_grad():
        for m in (model, src):
            m.policy.action_net.bias.fill_(4.0)
        mean = model.policy.get_distribution(x).distribution.mean
        plain = src.policy.get_distribution(x).distribution.mean
    assert mean.abs().max() < 1 and plain.max() > 1.5  # the plain mean leaves the bounds
    train("ppo", MIX, 64, tmp_path / "bm", bounded, init_from=ckpt, **kw)
    again = PPO.load(tmp_path / "bm" / "last_model.zip", device="cpu")
    assert isinstance(again.policy, BoundedMeanPolicy)
    with pytest.raises(ValueError, match="bounded_mean"):
        SACConfig(policy=PolicyConfig(bounded_mean=True))
