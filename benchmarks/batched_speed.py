"""Env-steps/s of the batched backend at 1-256 worlds on 1 and 2 threads, beside PyBullet.

    python benchmarks/batched_speed.py [--scenarios NarrowGap,Forest,Dynamic]
        [--worlds 1,16,64,256] [--threads 1,2] [--seconds 3] [--json out.json]
        [--threading-layer workqueue]
    python benchmarks/batched_speed.py --stages [--worlds 64,256] [--env-steps 20000]
    (--serial-resets: draw autoreset scenarios after the kernels, as before the overlap)

Every configuration runs the same policy (a seeded goal-seeking random walk, so episodes
last and autoresets happen at a realistic rate; resets are included in the time) with
the default observation (1024-ray lidar, 8 m), after a warm-up that excludes numba's
JIT compile and cache load. The PyBullet env is measured in the same run: one env in
this process, and stable-baselines3's `SubprocVecEnv` with 2 workers. Rates are
env-steps (one decision of one world, 0.1 s of flight) per wall-clock second, and per
CPU-second of this process (`_cpu`; robust to other load when one thread runs). The
machine's load average is recorded: on a shared machine every wall rate is a lower bound.

`--stages` instead profiles one thread's batched step by stage, in CPU time per env-step
(us): physics (controller, motors, 24 substeps, contact), lidar (the cast, and its float32
observation), clearance (GJK), autoreset (drawing the next scenario and packing its
obstacles, then loading it; `autoreset_draw` is the draw alone), and the rest (Python:
actions, rewards, infos, observation dict). Drawing and packing run after the kernels
here, not beside them as they do in a normal step.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import gymnasium as gym
import numpy as np

import sh_gym  # noqa: F401  (registers the ids)
from evaluation.machine import cpu_model, git_commit


def _policy(goal: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(N, 4) float32 actions: toward the goal at 0.6 v_max plus noise."""
    g = np.atleast_2d(goal)
    toward = 0.6 * g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-9)
    a = rng.normal(0.0, 0.3, (len(g), 4))
    a[:, :3] += toward
    return np.clip(a, -1, 1).astype(np.float32)


def _timed_loop(step, seconds: float) -> tuple[int, float, float]:
    """(env steps, wall s, CPU s of this process) of calling `step` for `seconds`."""
    n, t0, c0 = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < seconds:
        n += step()
    return n, time.perf_counter() - t0, time.process_time() - c0


def bench_batched(env_id: str, worlds: int, threads: int, seconds: float, overlap: bool = True):
    import numba

    numba.set_num_threads(threads)
    envs = gym.make_vec(env_id, num_envs=worlds, vectorization_mode="vector_entry_point")
    envs.unwrapped._overlap_resets = overlap  # False: draw scenarios after the kernels
    rng = np.random.default_rng(0)
    obs, _ = envs.reset(seed=0)
    state = {"obs": obs}
    for _ in range(3):  # warm-up
        state["obs"] = envs.step(_policy(state["obs"]["goal"], rng))[0]

    def step() -> int:
        state["obs"] = envs.step(_policy(state["obs"]["goal"], rng))[0]
        return worlds

    n, dt, cpu = _timed_loop(step, seconds)
    envs.close()
    return n / dt, n / cpu


def bench_pybullet(env_id: str, seconds: float):
    env = gym.make(env_id)
    rng = np.random.default_rng(0)
    state = {"obs": env.reset(seed=0)[0]}

    def step() -> int:
        obs, _, term, trunc, _ = env.step(_policy(state["obs"]["goal"], rng)[0])
        state["obs"] = env.reset()[0] if term or trunc else obs
        return 1

    step()
    n, dt, cpu = _timed_loop(step, seconds)
    env.close()
    return n / dt, n / cpu


def bench_subproc(env_id: str, seconds: float, workers: int = 2):
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = SubprocVecEnv([lambda: gym.make(env_id)] * workers, start_method="forkserver")
    rng = np.random.default_rng(0)
    state = {"obs": venv.reset()}

    def step() -> int:
        state["obs"] = venv.step(_policy(state["obs"]["goal"], rng))[0]
        return workers

    step()
    n, dt, _ = _timed_loop(step, seconds)  # the workers' CPU is not this process's
    venv.close()
    return n / dt, float("nan")


def profile_stages(env_id: str, worlds: int, env_steps: int) -> dict:
    """CPU us per env-step of each stage of the batched step (1 thread; module doc)."""
    import numba

    import sh_gym.batched.vector_env as V
    from sh_gym.batched.collision import clearance_worlds

    numba.set_num_threads(1)
    acc = dict.fromkeys(("physics", "observe", "draw", "load", "total", "clearance"), 0.0)
    saved = {}

    def timed(owner, name, key):
        f = getattr(owner, name)
        saved[(owner, name)] = f

        def g(*a, **k):
            c = time.process_time()
            out = f(*a, **k)
            acc[key] += time.process_time() - c
            return out

        setattr(owner, name, g)

    timed(V, "step_worlds", "physics")
    timed(V, "observe_worlds", "observe")
    timed(V.DroneNavVectorEnv, "_draw_scenario", "draw")
    timed(V.DroneNavVectorEnv, "_reset_world", "load")  # includes its draw
    try:
        envs = gym.make_vec(env_id, num_envs=worlds, vectorization_mode="vector_entry_point")
        env = envs.unwrapped
        env._overlap_resets = False
        rng = np.random.default_rng(0)
        obs, _ = envs.reset(seed=0)
        for _ in range(20):  # past the first, synchronised, episode starts
            obs = envs.step(_policy(obs["goal"], rng))[0]
        n_obs, okind, _, oc, orot, osz, obr, *_ = env.scene.arrays()
        # load the clearance kernel (numba's cache) before timing it
        clearance_worlds(env._pos, env._quat, env._prm, env._rotors, np.ones(worlds, bool),
                         n_obs, okind, oc, orot, osz, obr, np.empty(worlds))  # fmt: skip
        for k in acc:
            acc[k] = 0.0
        n = max(10, env_steps // worlds)
        resets = 0
        for _ in range(n):
            a = _policy(obs["goal"], rng)
            resets += int(env._done.sum())
            c = time.process_time()
            obs = envs.step(a)[0]
            acc["total"] += time.process_time() - c
            # the clearance share of the observation pass, measured again on its own
            n_obs, okind, _, oc, orot, osz, obr, *_ = env.scene.arrays()
            out = np.empty(worlds)
            c = time.process_time()
            clearance_worlds(env._pos, env._quat, env._prm, env._rotors, np.ones(worlds, bool),
                             n_obs, okind, oc, orot, osz, obr, out)  # fmt: skip
            acc["clearance"] += time.process_time() - c
        envs.close()
    finally:
        for (owner, name), f in saved.items():
            setattr(owner, name, f)
    us = {k: 1e6 * v / (n * worlds) for k, v in acc.items()}
    row = {
        "env_steps_per_cpu_s": 1e6 / us["total"],
        "physics": us["physics"],
        "lidar": us["observe"] - us["clearance"],
        "clearance": us["clearance"],
        "autoreset": us["load"],
        "autoreset_draw": us["draw"],  # the scenario generator's share of autoreset
        "other": us["total"] - us["physics"] - us["observe"] - us["load"],
        "total": us["total"],
        "resets_per_step": resets / n,
    }
    return row


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="NarrowGap,Forest,Dynamic")
    ap.add_argument("--worlds", default="1,16,64,256")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--stages", action="store_true", help="profile the step by stage instead")
    ap.add_argument(
        "--serial-resets",
        action="store_true",
        help="draw autoreset scenarios after the kernels, not beside them in a worker thread",
    )
    ap.add_argument("--env-steps", type=int, default=20000, help="per --stages configuration")
    ap.add_argument(
        "--threading-layer",
        default=None,
        help="numba threading layer (omp, workqueue, tbb); workqueue does not spin-wait, "
        "which matters on a machine shared with other work",
    )
    args = ap.parse_args(argv)
    if args.threading_layer:
        os.environ["NUMBA_THREADING_LAYER"] = args.threading_layer
    commit = git_commit()
    meta = {"cpu": cpu_model(), "cores": os.cpu_count(), "commit": commit,
            "load_before": os.getloadavg(), "serial_resets": args.serial_resets}  # fmt: skip
    rows = []
    if args.stages:
        worlds = args.worlds if args.worlds != "1,16,64,256" else "64,256"
        for name in args.scenarios.split(","):
            for w in (int(x) for x in worlds.split(",")):
                row = {"scenario": name, "worlds": w,
                       **profile_stages(f"ShGym/{name}-v1", w, args.env_steps)}  # fmt: skip
                rows.append(row)
                print(json.dumps({k: (round(v, 2) if isinstance(v, float) else v)
                                  for k, v in row.items()}))  # fmt: skip
        meta["load_after"] = os.getloadavg()
        print(json.dumps(meta))
        if args.json:
            with open(args.json, "w") as f:
                json.dump({"meta": meta, "rows": rows}, f, indent=1)
        return
    for name in args.scenarios.split(","):
        env_id = f"ShGym/{name}-v1"
        row = {"scenario": name}
        row["pybullet_1"], row["pybullet_1_cpu"] = bench_pybullet(env_id, args.seconds)
        row["pybullet_subproc_2"], _ = bench_subproc(env_id, args.seconds)
        for t in (int(x) for x in args.threads.split(",")):
            for w in (int(x) for x in args.worlds.split(",")):
                wall, cpu = bench_batched(env_id, w, t, args.seconds, not args.serial_resets)
                row[f"batched_{w}w_{t}t"], row[f"batched_{w}w_{t}t_cpu"] = wall, cpu
        best = max(v for k, v in row.items() if k.startswith("batched") and "cpu" not in k)
        row["best_over_pybullet_1"] = best / row["pybullet_1"]
        rows.append(row)
        print(json.dumps({k: (round(v, 1) if isinstance(v, float) else v) for k, v in row.items()}))
    import numba

    meta["load_after"] = os.getloadavg()
    meta["numba_threading_layer"] = numba.threading_layer()
    print(json.dumps(meta))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"meta": meta, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
