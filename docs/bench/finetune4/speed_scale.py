"""Does flying slower remove PPO's Forest collisions? Scale the policy's actions by s."""
import sys, json, numpy as np, torch
torch.set_num_threads(1)
from stable_baselines3 import PPO, SAC
from planners.rl.batched import evaluate_batched
from planners.rl.config import config_from_dict
ckpt, algo = sys.argv[1], sys.argv[2]
meta = json.load(open(ckpt.replace(".zip", ".json")))
cfg = config_from_dict(algo, meta["config"])
model = (PPO if algo == "ppo" else SAC).load(ckpt, device="cpu")
class Scaled:
    def __init__(self, s): self.s = s
    def predict(self, x, deterministic=True):
        a, st = model.predict(x, deterministic=deterministic)
        return np.clip(a, -1, 1) * self.s, st
n = int(sys.argv[3])
for s in [float(v) for v in sys.argv[4].split(",")]:
    row = {}
    for scen in ["Forest", "Window", "Clutter"]:
        pairs = [(scen, 100000 + i) for i in range(n if scen == "Forest" else n // 2)]
        r = evaluate_batched(Scaled(s), pairs, cfg.obs)
        row[scen] = (round(100 * np.mean([e["is_success"] for e in r]), 1), round(100 * np.mean([e["collision"] for e in r]), 1), round(np.mean([e["length"] for e in r if e["is_success"]]), 1))
    print(s, row, flush=True)
