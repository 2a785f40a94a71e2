"""Per-seed outcome and min clearance, Forest, batched: which seeds does each policy hit?"""
import sys, json, numpy as np, torch
torch.set_num_threads(1)
from stable_baselines3 import PPO, SAC
from planners.rl.batched import BatchedObservationEncoder, decode_actions
from planners.rl.config import config_from_dict
from sh_gym.batched.vector_env import DroneNavVectorEnv
def fly(ckpt, algo, seeds):
    meta = json.load(open(ckpt.replace(".zip", ".json")))
    cfg = config_from_dict(algo, meta["config"])
    model = (PPO if algo == "ppo" else SAC).load(ckpt, device="cpu")
    n = len(seeds)
    vec = DroneNavVectorEnv(n, "Forest", autoreset_mode="next_step", num_threads=1)
    spec = vec.lidar_spec
    enc = BatchedObservationEncoder(spec.directions, spec.max_range, vec.v_max, cfg.obs)
    raw, _ = vec.reset(seed=seeds)
    fin = np.zeros(n, bool); mins = np.full(n, np.inf); coll = np.zeros(n, bool); prev = np.zeros((n, 3))
    while not fin.all():
        act, _ = model.predict(enc(raw, *vec.world_bounds(), prev), deterministic=True)
        prev = np.clip(act, -1, 1)
        raw, rew, term, trunc, info = vec.step(decode_actions(act, raw["state"][:, 6:10]))
        live = ~fin; c = np.asarray(info["min_clearance"], float)
        mins[live] = np.minimum(mins[live], c[live])
        ended = (term | trunc) & live; coll[ended] = np.asarray(info["collision"])[ended]; fin |= ended
    return coll, mins
seeds = list(range(100000, 100600))
cp, mp = fly("planners/rl/checkpoints/ppo.zip", "ppo", seeds)
cs, ms = fly("planners/rl/checkpoints/sac.zip", "sac", seeds)
print("PPO collisions", cp.sum(), "SAC", cs.sum(), "both", (cp & cs).sum())
print("on PPO's collision seeds, SAC min clearance (m):", np.round(np.sort(ms[cp]), 3))
print("on SAC's collision seeds, PPO min clearance (m):", np.round(np.sort(mp[cs]), 3))
print("all seeds: SAC min clearance p50 %.3f; PPO %.3f" % (np.median(ms[~cs]), np.median(mp[~cp])))
print("corr of min clearances (non-colliding in both): %.2f" % np.corrcoef(mp[~cp & ~cs], ms[~cp & ~cs])[0, 1])
