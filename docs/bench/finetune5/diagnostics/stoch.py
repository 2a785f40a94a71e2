"""Shipped PPO on Forest, batched backend, selection seeds: deterministic (mean) vs sampled actions."""
import json, sys, time
import numpy as np, torch
from stable_baselines3 import PPO
from planners.rl.batched import evaluate_batched
from planners.rl.config import config_from_dict
torch.set_num_threads(1)
ck = sys.argv[1]; n = int(sys.argv[2])
meta = json.load(open(ck[:-4] + '.json'))
cfg = config_from_dict('ppo', meta['config'])
model = PPO.load(ck, device='cpu')
pairs = [('Forest', 100000 + i) for i in range(n)]
for det in (True, False):
    for rep in range(1 if det else 2):
        torch.manual_seed(rep)
        t = time.time()
        rows = evaluate_batched(model, pairs, cfg.obs, None, 1, deterministic=det)
        s = np.mean([r['is_success'] for r in rows]); c = np.mean([r['collision'] for r in rows])
        print(f"deterministic={det} rep={rep}: success {100*s:.1f}% collision {100*c:.1f}% ({time.time()-t:.0f} s)", flush=True)
