#!/usr/bin/env bash
# Build the wheel, install it into a fresh virtualenv away from the source tree, and run
# the installed package: the CLI, one SH-MPC episode, and the shipped RL checkpoints
# (package data). Catches what an editable install hides: a module or data file missing
# from the wheel, an import of the source tree, a dependency that only the dev venv has.
# Usage: .ci/wheel_smoke.sh PYTHON   (the dev venv's python, which has `build`)
set -euo pipefail
PY=${1:-.venv/bin/python}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
# Build from a copy of the committed-or-not source files (git ls-files), so setuptools'
# build/ and egg-info land in the scratch folder, not in the tree.
mkdir "$WORK/src"
(cd "$ROOT" && git ls-files -z --cached --others --exclude-standard | xargs -0 cp --parents -t "$WORK/src")
"$PY" -m build --wheel --no-isolation --outdir "$WORK/dist" "$WORK/src" > "$WORK/build.log" 2>&1 \
  || { cat "$WORK/build.log"; exit 1; }
WHEEL=$(ls "$WORK"/dist/*.whl)
python3 -m venv "$WORK/venv"
VPY="$WORK/venv/bin/python"
"$VPY" -m pip install -q --upgrade pip
"$VPY" -m pip install -q torch==2.13.0        # the CPU build on disk, before SB3 asks for torch
"$VPY" -m pip install -q "$WHEEL[rl]"
cd "$WORK"                                     # no source tree on the path
"$WORK/venv/bin/sh-gym" list > "$WORK/list.txt"
grep -q "sh-mpc" "$WORK/list.txt" && grep -q "NarrowGap" "$WORK/list.txt"
"$VPY" - <<'PY'
import pathlib

import gymnasium as gym

import planners
import sh_gym
from evaluation.rollout import run_episode

assert "site-packages" in sh_gym.__file__, sh_gym.__file__
result = run_episode("Clutter", "sh-mpc", seed=0)
assert not result.error, result.error
assert result.success, result
print(f"sh-mpc Clutter seed 0: success in {result.time_to_goal_s:.1f} s")
env = gym.make("ShGym/Clutter-v1")
for name in ("ppo", "sac"):
    policy = planners.make(name, env)
    obs, _ = env.reset(seed=1)
    action, _ = policy.predict(obs, deterministic=True)
    assert action.shape == (4,), action.shape
    print(name, "checkpoint loaded from", pathlib.Path(planners.__file__).parent)
env.close()
print("wheel smoke test passed:", pathlib.Path(sh_gym.__file__).parent)
PY
