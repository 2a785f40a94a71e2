"""Picklable stand-in episode functions for sweep tests (no env, no planner).

The planner name picks the behaviour: "fake" returns seed-determined metrics;
"fake-raise", "fake-hang" and "fake-die" misbehave on seed 1 (raise, sleep for
an hour, kill their own process); "fake-threads" fails every episode with its process's
thread variables in the message. `planner_config["sleep_s"]` slows each episode.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from evaluation.metrics import EpisodeResult

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def fake_episode(spec) -> EpisodeResult:
    time.sleep(float(spec.config.planner_config.get("sleep_s", 0.0)))
    if spec.planner == "fake-threads":  # report the worker's thread settings in its row
        raise RuntimeError("threads " + ",".join(os.environ.get(k, "-") for k in THREAD_VARS))
    if spec.seed == 1:
        if spec.planner == "fake-raise":
            raise ValueError("planner exploded on purpose")
        if spec.planner == "fake-hang":
            time.sleep(3600)
        if spec.planner == "fake-die":
            os._exit(3)
    rng = np.random.default_rng([spec.seed, len(spec.scenario.label)])
    steps = int(rng.integers(10, 100))
    pos = np.cumsum(rng.normal(size=(steps + 1, 3)), axis=0)
    success = bool(rng.random() < 0.6)
    return EpisodeResult(
        planner=spec.planner,
        scenario=spec.scenario.label,
        seed=spec.seed,
        success=success,
        collision=not success,
        steps=steps,
        time_to_goal_s=steps * 0.1 if success else float("nan"),
        path_length_m=float(rng.random() * 10),
        min_clearance_m=float(rng.random()),
        mean_speed_mps=float(rng.random() * 2),
        plan_ms_p50=1.0,
        plan_ms_p95=2.0,
        plan_ms_max=3.0,
        trajectory={"pos": pos, "plan_ms": np.ones(steps)},
    )


def main(argv: list[str]) -> None:
    """`python -m tests.evaluation.fake_episodes OUT N_SEEDS SLEEP_S WORKERS`: a fake sweep."""
    from evaluation.rollout import RolloutConfig, ScenarioRef
    from evaluation.sweep import episode_list, run_sweep

    out, n, sleep_s, workers = argv[0], int(argv[1]), float(argv[2]), int(argv[3])
    scen = [ScenarioRef("A", "ShGym/A-v0"), ScenarioRef("Bee", "ShGym/Bee-v0")]
    eps = episode_list(["fake"], scen, range(n), RolloutConfig(planner_config={"sleep_s": sleep_s}))
    rep = run_sweep(eps, out, workers=workers, episode_fn=fake_episode, progress=False)
    print(f"ran={rep.ran} skipped={rep.skipped}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
