"""PPO update anatomy on the shipped checkpoint: grad norms of the policy and value losses
(vs max_grad_norm) over the minibatches of one rollout on the batched training env."""
import json, sys
import numpy as np, torch
import torch.nn.functional as F
from stable_baselines3 import PPO
from planners.rl.batched import make_batched_vec_env
from planners.rl.config import config_from_dict
torch.set_num_threads(1)
ck = sys.argv[1]
meta = json.load(open(ck[:-4] + '.json'))
cfg = config_from_dict('ppo', meta['config'])
names = ["Forest", "Clutter", "NarrowGap", "Window", "Corridor"]
venv = make_batched_vec_env(names, 64, cfg.obs, cfg.reward, None, [3, 1.5, 1, 2, 0.5], 1, 0.05)
venv.seed(123)
model = PPO.load(ck, env=venv, device='cpu')
_, cb = model._setup_learn(10**6, None)
cb.on_training_start(locals(), globals())
for it in range(int(sys.argv[2]) if len(sys.argv) > 2 else 2):
    model.collect_rollouts(model.env, cb, model.rollout_buffer, n_rollout_steps=model.n_steps)
    buf = model.rollout_buffer
    r = buf.rewards.ravel()
    print(f"rollout {it}: rewards min {r.min():.1f} max {r.max():.1f}; returns std {buf.returns.std():.2f}; value rmse {np.sqrt(np.mean((buf.returns-buf.values)**2)):.2f}")
    pol = [p for n, p in model.policy.named_parameters() if 'value' not in n and 'vf' not in n]
    val = [p for n, p in model.policy.named_parameters() if 'value' in n or 'vf' in n]
    for data in buf.get(2048):
        values, logp, ent = model.policy.evaluate_actions(data.observations, data.actions)
        adv = data.advantages
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        ratio = torch.exp(logp - data.old_log_prob)
        pl = -torch.min(adv * ratio, adv * torch.clamp(ratio, 0.8, 1.2)).mean()
        vl = F.mse_loss(data.returns, values.flatten())
        model.policy.zero_grad(); pl.backward(retain_graph=True)
        gp = torch.sqrt(sum((p.grad**2).sum() for p in model.policy.parameters() if p.grad is not None))
        model.policy.zero_grad(); (model.vf_coef * vl).backward()
        gv = torch.sqrt(sum((p.grad**2).sum() for p in model.policy.parameters() if p.grad is not None))
        tot = torch.sqrt(gp**2 + gv**2)
        print(f"  |g_policy| {gp:.3f}  |vf_coef*g_value| {gv:.3f}  value loss {vl:.2f}  clip scale at 0.5 {min(1, 0.5/float(tot)):.3f}, at this config's {model.max_grad_norm} {min(1, model.max_grad_norm/float(tot)):.3f}")
