"""Anatomy of a policy's collisions (batched, selection seeds): where the obstacle it hits
was, relative to its velocity, in the last second."""
import sys, json, numpy as np, torch
torch.set_num_threads(1)
from stable_baselines3 import PPO, SAC
from planners.rl.batched import BatchedObservationEncoder, decode_actions, quat_to_matrices
from planners.rl.config import config_from_dict
from sh_gym.batched.vector_env import DroneNavVectorEnv
ckpt, algo, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
scen = sys.argv[4] if len(sys.argv) > 4 else "Forest"
cfg = config_from_dict(algo, json.load(open(ckpt.replace(".zip", ".json")))["config"])
model = (PPO if algo == "ppo" else SAC).load(ckpt, device="cpu")
vec = DroneNavVectorEnv(n, scen, autoreset_mode="next_step", num_threads=1)
spec = vec.lidar_spec
enc = BatchedObservationEncoder(spec.directions, spec.max_range, vec.v_max, cfg.obs)
raw, _ = vec.reset(seed=list(range(100000, 100000 + n)))
fin = np.zeros(n, bool); hist = [[] for _ in range(n)]; coll = np.zeros(n, bool)
prev = np.zeros((n, 3))
while not fin.all():
    x = enc(raw, *vec.world_bounds(), prev)
    act, _ = model.predict(x, deterministic=True)
    prev = np.clip(act, -1, 1)
    rot = quat_to_matrices(raw["state"][:, 6:10])
    lid = np.asarray(raw["lidar"], float)
    k = np.argmin(lid, axis=1)
    d_world = np.einsum("nij,nj->ni", rot, spec.directions[k])
    for i in np.flatnonzero(~fin):
        hist[i].append(dict(vel=raw["state"][i, 3:6].copy(), near=d_world[i], rng=lid[i, k[i]], act=prev[i].copy(),
                            ahead=np.min(np.where(spec.directions @ rot[i].T @ (raw["state"][i, 3:6] / max(1e-6, np.linalg.norm(raw["state"][i, 3:6]))) > np.cos(np.radians(30)), lid[i], np.inf))))
    raw, rew, term, trunc, info = vec.step(decode_actions(act, raw["state"][:, 6:10]))
    ended = (term | trunc) & ~fin
    coll[ended] = np.asarray(info["collision"])[ended]
    fin |= ended
hz = vec.decision_hz
print(f"{ckpt.split('/')[-1]} {scen}: {coll.sum()} collisions of {n}; decision rate {hz} Hz")
print("seed  speed  angle(vel, nearest) at -0/-0.5/-1 s   nearest range (m)   min range within 30deg of velocity at -1/-0.5 s   lateral act last 8")
for i in np.flatnonzero(coll):
    h = hist[i]
    def ang(j):
        e = h[max(0, len(h) - 1 - j)]; v = e["vel"]; s = np.linalg.norm(v)
        return np.degrees(np.arccos(np.clip(v @ e["near"] / max(s, 1e-6), -1, 1)))
    j5, j10 = int(0.5 * hz), int(1.0 * hz)
    e0 = h[-1]
    print(f"{100000+i} {np.linalg.norm(e0['vel']):5.2f}  {ang(0):5.0f} {ang(j5):5.0f} {ang(j10):5.0f}   "
          f"{h[-1]['rng']:.2f} {h[max(0,len(h)-1-j5)]['rng']:.2f} {h[max(0,len(h)-1-j10)]['rng']:.2f}   "
          f"{h[max(0,len(h)-1-j10)]['ahead']:.2f} {h[max(0,len(h)-1-j5)]['ahead']:.2f}   "
          + " ".join(f"{e['act'][1]:+.1f}" for e in h[-8:]))
