"""examples/train_sb3_ppo.py: stock SB3 (SubprocVecEnv x2, VecNormalize, MultiInputPolicy)
trains, saves, reloads and evaluates on a real sh-gym env, as the README's quick start does."""

import runpy
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
pytestmark = pytest.mark.rl
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "train_sb3_ppo.py"


def test_stock_ppo_example_trains_saves_and_evaluates(tmp_path):
    out = tmp_path / "run"
    # a real subprocess: the main guard is what lets SubprocVecEnv's workers re-import it
    done = subprocess.run(
        [
            sys.executable,
            str(EXAMPLE),
            "--env",
            "ShGym/Clutter-v1",
            "--timesteps",
            "64",
            "--n-steps",
            "32",
            "--eval-episodes",
            "1",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert (out / "ppo.zip").is_file() and (out / "vecnormalize.pkl").is_file()
    assert "mean return over 1 episodes" in done.stdout


def test_example_module_defines_no_side_effects_on_import():
    """Importing the example (as a worker process does) must not start training."""
    namespace = runpy.run_path(str(EXAMPLE), run_name="not_main")
    assert callable(namespace["main"]) and callable(namespace["train"])
