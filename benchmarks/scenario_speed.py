"""Thread CPU time of one scenario draw and of loading it into the batched backend's arrays.

    python benchmarks/scenario_speed.py [--scenarios Forest,NarrowGap,Dynamic] [--draws 300]
        [--repeats 5] [--json out.json]

Per scenario: `make_scenario(name, default_rng(seed))` for seeds 0..draws-1 (what every
autoreset of either backend runs), then `sh_gym.batched.scene.Scene.set_world` of those
specs (the batched backend's packing), each timed with `time.thread_time` (this thread's
CPU, robust to other load) and reported as the median over `repeats` passes, in us per
reset. To compare two versions, run this file under each (PYTHONPATH) in turn.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from evaluation.machine import git_commit
from sh_gym.batched.scene import Scene
from sh_gym.scenarios import make_scenario


def time_scenario(name: str, draws: int, repeats: int) -> dict:
    """Median thread-CPU us per draw and per pack of `name` over `repeats` passes."""
    make_scenario(name, np.random.default_rng(0))  # imports, kernel compile or cache load
    scene = Scene(1, 64)
    draw, pack = [], []
    for _ in range(repeats):
        t = time.thread_time()
        specs = [make_scenario(name, np.random.default_rng(s)) for s in range(draws)]
        draw.append((time.thread_time() - t) / draws)
        t = time.thread_time()
        for spec in specs:
            scene.set_world(0, spec)
        pack.append((time.thread_time() - t) / draws)
    n_obs = float(np.mean([len(s.obstacles) for s in specs]))
    return {
        "scenario": name,
        "draw_us": 1e6 * float(np.median(draw)),
        "pack_us": 1e6 * float(np.median(pack)),
        "obstacles": n_obs,
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="NarrowGap,Forest,Dynamic")
    ap.add_argument("--draws", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    commit = git_commit()
    meta = {"commit": commit, "load_before": os.getloadavg()}
    rows = []
    for name in args.scenarios.split(","):
        row = time_scenario(name, args.draws, args.repeats)
        rows.append(row)
        print(json.dumps({k: round(v, 1) if isinstance(v, float) else v for k, v in row.items()}))
    meta["load_after"] = os.getloadavg()
    print(json.dumps(meta))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"meta": meta, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
