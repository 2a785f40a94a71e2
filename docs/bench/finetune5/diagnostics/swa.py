"""Weight-average PPO checkpoints; evaluate the average and members on Forest seeds (batched)."""
import json, sys, time
import numpy as np, torch
from stable_baselines3 import PPO
from planners.rl.batched import evaluate_batched
from planners.rl.config import config_from_dict
torch.set_num_threads(1)
n = int(sys.argv[1]); scen = sys.argv[2]; paths = sys.argv[3:]
meta = json.load(open(paths[0][:-4] + '.json'))
cfg = config_from_dict('ppo', meta['config'])
models = [PPO.load(p, device='cpu') for p in paths]
avg = PPO.load(paths[0], device='cpu')
sd = {k: torch.stack([m.policy.state_dict()[k].float() for m in models]).mean(0) for k in avg.policy.state_dict()}
avg.policy.load_state_dict(sd)
pairs = [(scen, 100000 + i) for i in range(n)]
def ev(m, name):
    t = time.time(); rows = evaluate_batched(m, pairs, cfg.obs, None, 1)
    c = np.array([r['collision'] for r in rows]); s = np.array([r['is_success'] for r in rows])
    print(f"{name:>28}: success {100*s.mean():.1f}% collision {100*c.mean():.1f}% ({time.time()-t:.0f} s)", flush=True)
    return set(np.flatnonzero(c))
sets = []
ev(avg, f"average of {len(models)}")
for p, m in zip(paths, models):
    sets.append(ev(m, p.split('/')[-3] + ' ' + p.split('_')[-1][:-4]))
from collections import Counter
cnt = Counter(i for s in sets for i in s)
print("seeds colliding in k of the members:", sorted(Counter(cnt.values()).items()))
