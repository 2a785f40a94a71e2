"""Action-averaging ensemble of PPO checkpoints on selection seeds (batched): a diagnostic."""
import json, sys, time
import numpy as np, torch
from stable_baselines3 import PPO
from planners.rl.batched import evaluate_batched
from planners.rl.config import config_from_dict
torch.set_num_threads(1)
n = int(sys.argv[1]); scen = sys.argv[2]; paths = sys.argv[3:]
cfg = config_from_dict('ppo', json.load(open(paths[0][:-4] + '.json'))['config'])
models = [PPO.load(p, device='cpu') for p in paths]
class Ens:
    def predict(self, x, deterministic=True):
        return np.mean([m.predict(x, deterministic=True)[0] for m in models], axis=0), None
for sc in scen.split(','):
    t = time.time(); rows = evaluate_batched(Ens(), [(sc, 100000 + i) for i in range(n)], cfg.obs, None, 1)
    c = np.mean([r['collision'] for r in rows]); s = np.mean([r['is_success'] for r in rows])
    print(f"{sc} ensemble of {len(models)}: success {100*s:.1f}% collision {100*c:.1f}% ({time.time()-t:.0f} s)", flush=True)
