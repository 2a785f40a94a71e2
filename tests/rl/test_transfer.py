"""Starting a finer-lidar policy from a coarser checkpoint (planners.rl.transfer)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402

import sh_gym  # noqa: E402, F401
from planners.rl.batched import BatchedObservationEncoder  # noqa: E402
from planners.rl.config import ObsConfig, PolicyConfig, PPOConfig, SACConfig  # noqa: E402
from planners.rl.train import RunSpec, TrainingRun, make_vec_env, train  # noqa: E402
from planners.rl.transfer import refine_lidar_weights, refinement_factors  # noqa: E402
from planners.rl.wrappers import N_VEC  # noqa: E402
from sh_gym.batched.mix import ScenarioMix  # noqa: E402
from sh_gym.batched.vector_env import DroneNavVectorEnv  # noqa: E402

pytestmark = pytest.mark.rl
MIX = ["Forest", "Window"]
SHORT = {name: {"time_limit": 3.0} for name in MIX}
COARSE = ObsConfig()  # 6 x 24, the shipped image
FINE = ObsConfig(n_elevation=12, n_azimuth=48)


def fine_from_coarse(x: np.ndarray, coarse: ObsConfig, fine: ObsConfig) -> np.ndarray:
    """Observations whose fine cells each repeat their coarse cell's value."""
    fe, fa = fine.n_elevation // coarse.n_elevation, fine.n_azimuth // coarse.n_azimuth
    n = coarse.n_elevation * coarse.n_azimuth
    img = x[:, :n].reshape(-1, coarse.n_elevation, coarse.n_azimuth)
    img = np.repeat(np.repeat(img, fe, axis=1), fa, axis=2).reshape(len(x), -1)
    return np.concatenate([img, x[:, n:]], axis=1)


def test_coarse_cells_are_the_minimum_of_their_fine_cells_on_flown_scans():
    """The nesting the transfer relies on, with the real encoder on real scans."""
    n = 8
    env = DroneNavVectorEnv(n, ScenarioMix(("Forest", "Window")), autoreset_mode="same_step")
    raw, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        raw, *_ = env.step(rng.uniform(-1, 1, (n, 4)))
    spec, (lo, hi) = env.lidar_spec, env.world_bounds()

    def encode(cfg):
        return BatchedObservationEncoder(spec.directions, spec.max_range, env.v_max, cfg)(
            raw, lo, hi
        )

    coarse, fine = encode(COARSE), encode(FINE)
    nc = COARSE.n_elevation * COARSE.n_azimuth
    pooled = fine[:, : 4 * nc].reshape(n, 6, 2, 24, 2).min(axis=(2, 4)).reshape(n, -1)
    np.testing.assert_array_equal(pooled, coarse[:, :nc])
    np.testing.assert_array_equal(fine[:, 4 * nc :], coarse[:, nc:])
    assert (pooled < 1).any()  # the scans saw obstacles


def test_the_near_field_image_is_the_lidar_image_clipped_at_its_range_per_env_and_batched():
    """ObsConfig.near_field: min(range, near_field) / near_field per cell, after the previous
    action; the batched encoder gives the per-env encoder's vector world by world."""
    import gymnasium as gym

    from planners.rl.wrappers import ObservationEncoder

    cfg = ObsConfig(previous_action=True, near_field=1.0)
    pb = gym.make("ShGym/Forest-v1")
    raw, _ = pb.reset(seed=2)
    for _ in range(30):  # fly into the forest so some cells are within 1 m
        raw, *_ = pb.step(np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32))
    iface = pb.unwrapped.planner_interface()
    prev = np.array([0.2, -0.4, 0.1])
    x = ObservationEncoder(iface, cfg)(raw, prev)
    plain = ObservationEncoder(iface)(raw)
    n = 144
    near = np.clip(plain[:n] * iface.lidar.max_range / 1.0, 0, 1)
    np.testing.assert_allclose(x[-n:], near, atol=1e-5)
    np.testing.assert_allclose(x[: n + 13], plain, atol=1e-7)
    np.testing.assert_allclose(x[n + 13 : n + 16], prev, atol=1e-7)
    assert 0 < near.min() < 1  # a tree is within the near field
    lo, hi = np.asarray(iface.bounds_min)[None], np.asarray(iface.bounds_max)[None]
    batch = {k: np.asarray(v)[None] for k, v in raw.items()}
    enc = BatchedObservationEncoder(iface.lidar.directions, iface.lidar.max_range,
                                    iface.action_scaling.v_max, cfg)  # fmt: skip
    np.testing.assert_allclose(enc(batch, lo, hi, prev[None])[0], x, atol=1e-6)
    pb.close()


def test_refinement_factors_accepts_integer_refinements_only():
    assert refinement_factors(COARSE, COARSE) is None
    assert refinement_factors(COARSE, FINE) == (2, 2)
    assert refinement_factors(COARSE, ObsConfig(n_azimuth=72)) == (1, 3)
    for bad in (ObsConfig(n_azimuth=36), ObsConfig(n_azimuth=12),
                ObsConfig(n_azimuth=48, lidar_scaling="log")):  # fmt: skip
        with pytest.raises(ValueError, match="refine"):
            refinement_factors(COARSE, bad)
    for old, bad in ((ObsConfig(previous_action=True), COARSE),
                     (ObsConfig(near_field=1.0), ObsConfig(near_field=2.0))):  # fmt: skip
        with pytest.raises(ValueError, match="may only"):
            refinement_factors(old, bad)


def test_refined_first_layer_computes_the_same_on_images_that_agree_within_cells():
    rng = np.random.default_rng(1)
    nc, nf, extra = 144, 576, 13
    old = {"w": torch.as_tensor(rng.normal(size=(7, nc + extra))), "b": torch.ones(7)}
    new = refine_lidar_weights(old, COARSE, FINE, {"w": torch.zeros(7, nf + extra),
                                                   "b": torch.zeros(7)})  # fmt: skip
    x = rng.uniform(size=(5, nc + extra))
    y = torch.as_tensor(fine_from_coarse(x, COARSE, FINE))
    torch.testing.assert_close(y @ new["w"].T, torch.as_tensor(x) @ old["w"].T, rtol=0, atol=1e-12)
    torch.testing.assert_close(new["b"], old["b"])
    with pytest.raises(ValueError, match="cannot become"):
        refine_lidar_weights(old, COARSE, FINE, {"w": torch.zeros(8, nf + extra), "b": old["b"]})


@pytest.mark.parametrize(
    ("algo", "new_obs"),
    [("ppo", FINE), ("sac", FINE), ("ppo", ObsConfig(n_azimuth=48, previous_action=True)),
     ("sac", ObsConfig(previous_action=True)), ("ppo", ObsConfig(near_field=1.0)),
     ("sac", ObsConfig(n_azimuth=48, previous_action=True, near_field=1.0))],
)  # fmt: skip
def test_a_richer_observation_starts_from_a_plain_checkpoint_acting_as_it_did(
    tmp_path, algo, new_obs
):
    """--init-from a 6 x 24 checkpoint with a finer image and/or the previous action: on
    observations whose fine cells repeat the coarse ones, whatever the previous action, the
    new model's actions (and SAC's Q values) equal the old model's; it then trains, and the
    exported planner flies a PyBullet episode (it keeps its own previous action)."""
    import gymnasium as gym
    from stable_baselines3 import PPO, SAC

    from planners.rl.loading import load_policy

    net = PolicyConfig(net_arch=(32, 32))
    cfg = (PPOConfig(n_steps=16, batch_size=64, n_epochs=1, policy=net) if algo == "ppo" else
           SACConfig(learning_starts=32, batch_size=32, gradient_steps=1, policy=net))  # fmt: skip
    kw = dict(n_envs=4, backend="batched", eval_freq=10_000, n_eval_seeds=1,
              checkpoint_freq=10_000, progress=False, env_kwargs=SHORT)  # fmt: skip
    train(algo, MIX, 64, tmp_path / "coarse", cfg, **kw)
    ckpt = tmp_path / "coarse" / "last_model.zip"
    fine_cfg = dataclasses.replace(cfg, obs=new_obs)
    spec = RunSpec(algo, tuple(MIX), 64, tmp_path / "fine", init_from=ckpt, **kw)
    model = TrainingRun(spec, fine_cfg).build_model(make_vec_env(spec, fine_cfg))
    src = (PPO if algo == "ppo" else SAC).load(ckpt, device="cpu")
    rng = np.random.default_rng(2)
    x = rng.uniform(size=(16, src.observation_space.shape[0])).astype(np.float32)
    y = fine_from_coarse(x, COARSE, new_obs)
    if new_obs.previous_action:
        y = np.concatenate([y, rng.uniform(-1, 1, (16, 3))], axis=1).astype(np.float32)
    if new_obs.near_field:
        near = rng.uniform(size=(16, new_obs.n_elevation * new_obs.n_azimuth))
        y = np.concatenate([y, near], axis=1).astype(np.float32)
    assert y.shape[1] == model.observation_space.shape[0]
    a_src, _ = src.predict(x, deterministic=True)
    a_new, _ = model.predict(y, deterministic=True)
    np.testing.assert_allclose(a_new, a_src, atol=1e-5)
    if algo == "sac":
        act = torch.as_tensor(a_src)
        with torch.no_grad():
            q_src = src.critic(torch.as_tensor(x), act)
            q_new = model.critic(torch.as_tensor(y), act)
        for qs, qn in zip(q_src, q_new, strict=True):
            torch.testing.assert_close(qn, qs, atol=1e-5, rtol=0)
    train(algo, MIX, 64, tmp_path / "fine", fine_cfg, init_from=ckpt, **kw)
    env = gym.make("ShGym/Forest-v1")
    planner = load_policy(algo, env, tmp_path / "fine" / "last_model.zip")
    assert planner.model.observation_space.shape == model.observation_space.shape
    obs, _ = env.reset(seed=0)
    planner.reset()
    for _ in range(3):
        action, _ = planner.predict(obs)
        obs, *_ = env.step(action)
    if new_obs.previous_action:  # the planner remembers the action it took, heading frame
        x_next = planner.encoder(obs, planner.previous[0])
        cols = slice(new_obs.n_elevation * new_obs.n_azimuth + N_VEC, None)
        assert np.abs(x_next[cols][:3]).max() > 0
        # a batch forgets the previous action only of the worlds whose episode starts
        seen, real = [], planner.model.predict
        planner.model.predict = lambda x, **kw: (seen.append(x.copy()), real(x, **kw))[1]
        both = {k: np.stack([v, v]) for k, v in obs.items()}
        planner.predict(both)
        planner.predict(both, episode_start=np.array([True, False]))
        assert not seen[1][0, cols][:3].any() and seen[1][1, cols][:3].any()
    env.close()


def test_a_finer_image_is_refused_for_the_conv_extractor(tmp_path):
    conv = PolicyConfig(extractor="conv", conv_channels=(4, 4), net_arch=(16,))
    cfg = PPOConfig(n_steps=16, batch_size=64, n_epochs=1, policy=conv)
    kw = dict(n_envs=4, backend="batched", eval_freq=10_000, n_eval_seeds=1,
              checkpoint_freq=10_000, progress=False, env_kwargs=SHORT)  # fmt: skip
    train("ppo", MIX, 64, tmp_path / "coarse", cfg, **kw)
    fine_cfg = dataclasses.replace(cfg, obs=ObsConfig(n_azimuth=48))
    spec = RunSpec("ppo", tuple(MIX), 64, tmp_path / "fine",
                   init_from=tmp_path / "coarse" / "last_model.zip", **kw)  # fmt: skip
    with pytest.raises(ValueError, match="mlp extractor"):
        TrainingRun(spec, fine_cfg).build_model(make_vec_env(spec, fine_cfg))


def test_the_previous_action_is_each_worlds_last_action_and_zero_after_a_restart():
    """BatchedLearningVecEnv with ObsConfig(previous_action=True): the last three columns
    are the (clipped) action each world just took, zeros where an episode restarted, and the
    terminal observation carries the action that ended it; the per-env encoder agrees and
    refuses to encode without one."""
    from planners.rl.batched import make_batched_vec_env
    from planners.rl.config import RewardConfig
    from planners.rl.wrappers import ObservationEncoder

    cfg = ObsConfig(previous_action=True)
    env = make_batched_vec_env(MIX, 6, cfg, RewardConfig(), env_kwargs=SHORT)
    env.seed(4)
    obs = env.reset()
    np.testing.assert_array_equal(obs[:, -3:], 0.0)
    rng = np.random.default_rng(3)
    restarts = 0
    for _ in range(80):
        actions = rng.uniform(-1.5, 1.5, (6, 3))
        obs, _, dones, infos = env.step(actions)
        expect = np.where(dones[:, None], 0.0, np.clip(actions, -1, 1))
        np.testing.assert_allclose(obs[:, -3:], expect, atol=1e-6)
        for i in np.flatnonzero(dones):
            np.testing.assert_allclose(infos[i]["terminal_observation"][-3:],
                                       np.clip(actions[i], -1, 1), atol=1e-6)  # fmt: skip
        restarts += int(dones.sum())
    assert restarts > 0
    env.close()
    import gymnasium as gym

    pb = gym.make("ShGym/Forest-v1")
    raw, _ = pb.reset(seed=1)
    enc = ObservationEncoder(pb.unwrapped.planner_interface(), cfg)
    x = enc(raw, np.array([0.5, -2.0, 0.0]))
    np.testing.assert_allclose(x[-3:], [0.5, -1.0, 0.0])
    np.testing.assert_allclose(x[:-3], ObservationEncoder(pb.unwrapped.planner_interface())(raw))
    with pytest.raises(ValueError, match="previous action"):
        enc(raw)
    pb.close()


def _tiny_ppo_checkpoint(tmp_path):
    """A 64-step PPO run on MIX: (its config, the run's keywords, its last checkpoint)."""
    cfg = PPOConfig(n_steps=16, batch_size=64, n_epochs=1, policy=PolicyConfig(net_arch=(16,)))
    kw = dict(n_envs=4, backend="batched", eval_freq=10_000, n_eval_seeds=1,
              checkpoint_freq=10_000, progress=False, env_kwargs=SHORT)  # fmt: skip
    train("ppo", MIX, 64, tmp_path / "base", cfg, **kw)
    return cfg, kw, tmp_path / "base" / "last_model.zip"


def _fine_tuned_model(out, cfg, kw, ckpt):
    """The model a new run at `out` with `cfg` starts from `ckpt` with (not trained)."""
    spec = RunSpec("ppo", tuple(MIX), 64, out, init_from=ckpt, **kw)
    return TrainingRun(spec, cfg).build_model(make_vec_env(spec, cfg))


def test_reset_log_std_starts_a_fine_tune_at_log_std_init_and_keeps_the_rest(tmp_path):
    from stable_baselines3 import PPO

    cfg, kw, ckpt = _tiny_ppo_checkpoint(tmp_path)
    src = PPO.load(ckpt, device="cpu").policy.state_dict()
    for reset in (False, True):
        tuned = dataclasses.replace(cfg, log_std_init=-2.0, reset_log_std=reset)
        got = _fine_tuned_model(tmp_path / f"ft{reset}", tuned, kw, ckpt).policy.state_dict()
        want = torch.full_like(src["log_std"], -2.0) if reset else src["log_std"]
        torch.testing.assert_close(got["log_std"], want, rtol=0, atol=0)
        assert all(torch.equal(v, src[k]) for k, v in got.items() if k != "log_std")
    assert not torch.equal(src["log_std"], torch.full_like(src["log_std"], -2.0))


def test_reset_optimizer_starts_adam_afresh_and_keeps_the_weights(tmp_path):
    cfg, kw, ckpt = _tiny_ppo_checkpoint(tmp_path)
    models = {}
    for reset in (False, True):
        tuned = dataclasses.replace(cfg, max_grad_norm=10.0, reset_optimizer=reset)
        models[reset] = _fine_tuned_model(tmp_path / f"opt{reset}", tuned, kw, ckpt)
    kept, fresh = models[False].policy, models[True].policy
    assert len(kept.optimizer.state) > 0 and len(fresh.optimizer.state) == 0
    assert fresh.optimizer.param_groups[0]["lr"] == kept.optimizer.param_groups[0]["lr"]
    params = dict(fresh.named_parameters())
    assert all(torch.equal(p, params[k]) for k, p in kept.named_parameters())
    assert {id(p) for g in fresh.optimizer.param_groups for p in g["params"]} == {
        id(p) for p in fresh.parameters()
    }


def test_the_pybullet_training_stack_feeds_back_the_agents_last_action():
    from planners.rl.wrappers import make_learning_env

    env = make_learning_env(["Forest"], ObsConfig(previous_action=True), None, {})
    x, _ = env.reset(seed=5)
    np.testing.assert_array_equal(x[-3:], 0.0)
    assert x.shape == env.observation_space.shape
    for a in ([0.5, 2.0, -0.3], [-1.0, 0.2, 0.0]):
        x, *_ = env.step(np.asarray(a, dtype=np.float32))
        np.testing.assert_allclose(x[-3:], np.clip(a, -1, 1), atol=1e-7)
    x, _ = env.reset(seed=6)
    np.testing.assert_array_equal(x[-3:], 0.0)
    env.close()
