"""Per-episode minimum clearance (m) in Forest, batched, seeds 100000+: PPO vs SAC."""
import sys, json, numpy as np, torch
torch.set_num_threads(1)
from stable_baselines3 import PPO, SAC
from planners.rl.batched import BatchedObservationEncoder, decode_actions
from planners.rl.config import config_from_dict
from sh_gym.batched.vector_env import DroneNavVectorEnv
ckpt, algo, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
scen = sys.argv[4] if len(sys.argv) > 4 else "Forest"
meta = json.load(open(ckpt.replace(".zip", ".json")))
cfg = config_from_dict(algo, meta["config"])
model = (PPO if algo == "ppo" else SAC).load(ckpt, device="cpu")
seeds = list(range(100000, 100000 + n))
vec = DroneNavVectorEnv(n, scen, autoreset_mode="next_step", num_threads=1)
spec = vec.lidar_spec
enc = BatchedObservationEncoder(spec.directions, spec.max_range, vec.v_max, cfg.obs)
raw, _ = vec.reset(seed=seeds)
fin = np.zeros(n, bool); mins = np.full(n, np.inf); coll = np.zeros(n, bool); succ = np.zeros(n, bool)
prev = np.zeros((n, 3)); speed_at_min = np.zeros(n); steps_close = np.zeros(n)
while not fin.all():
    x = enc(raw, *vec.world_bounds(), prev)
    act, _ = model.predict(x, deterministic=True)
    prev = np.clip(act, -1, 1)
    raw, rew, term, trunc, info = vec.step(decode_actions(act, raw["state"][:, 6:10]))
    c = np.asarray(info["min_clearance"], float)
    live = ~fin
    better = live & (c < mins)
    speed_at_min[better] = np.linalg.norm(raw["state"][better, 3:6], axis=1)
    mins[live] = np.minimum(mins[live], c[live])
    steps_close[live] += c[live] < 0.15
    ended = (term | trunc) & live
    coll[ended] = np.asarray(info["collision"])[ended]; succ[ended] = np.asarray(info["is_success"])[ended]
    fin |= ended
ok = ~coll
q = np.percentile(mins[ok], [5, 25, 50, 75])
print(ckpt.split("/")[-1], algo, scen, "coll %.1f%%" % (100 * coll.mean()), "min clearance of non-colliding episodes p5/p25/p50/p75 (m):", np.round(q, 3),
      "share with min < 0.1 m: %.1f%%" % (100 * np.mean(mins[ok] < 0.1)), "steps < 0.15 m per episode: %.2f" % steps_close.mean(),
      "speed at the closest point p50 %.2f m/s" % np.median(speed_at_min[ok]))
