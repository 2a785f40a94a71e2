"""The shipped PPO and SAC with and without the SH safety shield (issue 20).

Every episode is flown by the harness's own rollout (`evaluation.rollout`, the metrics of
`episodes.csv`), one process, one episode at a time; for the shielded planners the
shield's per-episode statistics (`SHShield.episode_summary`: fraction of steps changed,
mean and max |delta a|, fallbacks) are added as columns, and its per-step CPU time
(perception + projection + fallback, `time.thread_time`) is kept for the latency
percentiles. Resumable: rows already in the CSV are skipped.

    nice -n 10 python benchmarks/shield_sweep.py --seeds 0-19 --out docs/bench/shield
    python benchmarks/shield_sweep.py --summary-only --out docs/bench/shield
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import time
from pathlib import Path

import numpy as np

from evaluation.machine import cpu_model, git_commit

PLANNERS = ("ppo", "ppo+shield", "sac", "sac+shield")
SCENARIOS = ("Forest", "Clutter", "NarrowGap", "Window")
SHIELD_COLUMNS = ("changed_fraction", "delta_mean", "delta_max", "shield_fallbacks")


def _done(csv_path: Path) -> set[tuple[str, str, int]]:
    if not csv_path.exists():
        return set()
    with csv_path.open() as fh:
        return {(r["label"], r["scenario"], int(r["seed"])) for r in csv.DictReader(fh)}


def run(seeds: list[int], out: Path, planners_: tuple[str, ...], scenarios: tuple[str, ...]):
    import gymnasium as gym

    import planners
    import sh_gym  # noqa: F401
    from evaluation.metrics import CSV_COLUMNS, format_value
    from evaluation.rollout import RolloutConfig, _fly, resolve_scenario

    out.mkdir(parents=True, exist_ok=True)
    csv_path, steps_path = out / "episodes.csv", out / "shield_steps.jsonl"
    done = _done(csv_path)
    columns = [*CSV_COLUMNS, *SHIELD_COLUMNS]
    new_file = not csv_path.exists()
    cfg = RolloutConfig()
    with csv_path.open("a", newline="") as fh, steps_path.open("a") as steps_fh:
        writer = csv.DictWriter(fh, fieldnames=columns)
        if new_file:
            writer.writeheader()
        for scenario in scenarios:
            ref = resolve_scenario(scenario)
            for name in planners_:
                todo = [s for s in seeds if (name, ref.label, s) not in done]
                if not todo:
                    continue
                env = gym.make(ref.env_id, **ref.kwargs)
                planner = planners.make(name, env)
                for seed in todo:
                    t0 = time.perf_counter()
                    res = _fly((env, planner), ref, name, seed, cfg)
                    res.label = name
                    row = {k: format_value(v) for k, v in res.row().items()}
                    summary = getattr(planner, "episode_summary", None)
                    if callable(summary):
                        s = summary()
                        row.update(
                            changed_fraction=format_value(s["changed_fraction"]),
                            delta_mean=format_value(s["delta_mean"]),
                            delta_max=format_value(s["delta_max"]),
                            shield_fallbacks=str(s["fallbacks"]),
                        )
                        cpu = [r.cpu_ms["perception"] + r.cpu_ms["shield"] for r in planner.records]
                        steps_fh.write(
                            json.dumps(
                                {
                                    "label": name,
                                    "scenario": ref.label,
                                    "seed": seed,
                                    "shield_cpu_ms": [round(c, 3) for c in cpu],
                                }
                            )
                            + "\n"
                        )
                        steps_fh.flush()
                    writer.writerow(row)
                    fh.flush()
                    print(
                        f"{name:11s} {ref.label:9s} seed {seed:3d}: success={res.success} "
                        f"collision={res.collision} steps={res.steps} "
                        f"({time.perf_counter() - t0:.1f} s)",
                        flush=True,
                    )
                env.close()


def _pct(x: np.ndarray) -> str:
    return f"{100 * np.mean(x):.0f}%" if len(x) else "-"


def _conditions(meta: dict) -> str:
    """The run's niceness and 1-min load average (start, end) as recorded in meta.json."""
    if "load_start" not in meta:
        return "niceness and load not recorded"
    return (
        f"nice {meta.get('nice', '?')}, load average {meta['load_start']} at the start and "
        f"{meta.get('load_end', '?')} at the end"
    )


def summary(out: Path, seeds: list[int] | None = None) -> str:
    """summary.md (and summary.json) from episodes.csv and shield_steps.jsonl, over `seeds`
    (None: every row)."""
    with (out / "episodes.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    if seeds is not None:
        rows = [r for r in rows if int(r["seed"]) in set(seeds)]
    lat: dict[tuple[str, str], list[float]] = {}
    steps_path = out / "shield_steps.jsonl"
    if steps_path.exists():
        for line in steps_path.read_text().splitlines():
            d = json.loads(line)
            if seeds is not None and d["seed"] not in set(seeds):
                continue
            lat.setdefault((d["label"], d["scenario"]), []).extend(d["shield_cpu_ms"])
    meta = json.loads((out / "meta.json").read_text()) if (out / "meta.json").exists() else {}
    lines = [
        "# The shipped PPO and SAC with and without the SH safety shield",
        "",
        f"`{meta.get('command', 'benchmarks/shield_sweep.py')}` at commit "
        f"`{meta.get('commit', '?')}`, {meta.get('cpu', '?')}, "
        f"{_conditions(meta)}. Seeds "
        f"{meta.get('summary_seeds', meta.get('seeds', '?'))}. "
        "Changed: share of steps whose action the shield changed; "
        "|delta a|: Euclidean norm of the change in action units ([-1, 1]; x 2 m/s for the "
        "velocity), mean over all steps and max over episodes; shield CPU ms: perception "
        "(SH fit) + projection + fallback per step, this thread's CPU time, pooled over "
        "every step.",
        "",
        "| scenario | planner | episodes | success | collision | stuck / other | changed "
        "| mean abs(delta a) | max abs(delta a) | fallback steps | shield CPU ms p50 / p95 |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    table = []
    # the default planners first, then any other label in the CSV (e.g. an older checkpoint)
    labels = [*PLANNERS, *sorted({r["label"] for r in rows} - set(PLANNERS))]
    for scenario in SCENARIOS:
        for name in labels:
            sel = [r for r in rows if r["scenario"] == scenario and r["label"] == name]
            if not sel:
                continue
            succ = np.array([r["success"] == "1" for r in sel])
            coll = np.array([r["collision"] == "1" for r in sel])
            other = ~(succ | coll)
            entry = {
                "scenario": scenario,
                "planner": name,
                "episodes": len(sel),
                "success": float(succ.mean()),
                "collision": float(coll.mean()),
            }
            cells = [scenario, name, str(len(sel)), _pct(succ), _pct(coll), _pct(other)]
            if name.endswith("+shield"):
                steps = np.array([int(r["steps"]) for r in sel], dtype=float)
                changed = np.array([float(r["changed_fraction"]) for r in sel])
                dmean = np.array([float(r["delta_mean"]) for r in sel])
                dmax = np.array([float(r["delta_max"]) for r in sel])
                fb = np.array([int(r["shield_fallbacks"]) for r in sel])
                cpu = np.asarray(lat.get((name, scenario), []), dtype=float)
                w = steps / steps.sum()
                entry.update(
                    changed_fraction=float(np.sum(w * changed)),
                    delta_mean=float(np.sum(w * dmean)),
                    delta_max=float(dmax.max()),
                    fallback_steps=int(fb.sum()),
                    shield_cpu_ms_p50=float(np.percentile(cpu, 50)) if len(cpu) else None,
                    shield_cpu_ms_p95=float(np.percentile(cpu, 95)) if len(cpu) else None,
                )
                cells += [
                    f"{100 * entry['changed_fraction']:.0f}%",
                    f"{entry['delta_mean']:.3f}",
                    f"{entry['delta_max']:.2f}",
                    f"{entry['fallback_steps']} of {int(steps.sum())}",
                    (
                        f"{entry['shield_cpu_ms_p50']:.1f} / {entry['shield_cpu_ms_p95']:.1f}"
                        if len(cpu)
                        else "-"
                    ),
                ]
            else:
                cells += ["-"] * 5
            table.append(entry)
            lines.append("| " + " | ".join(cells) + " |")
    (out / "summary.json").write_text(json.dumps({"meta": meta, "rows": table}, indent=1) + "\n")
    text = "\n".join(lines) + "\n"
    (out / "summary.md").write_text(text)
    return text


def _seeds(text: str) -> list[int]:
    from evaluation.sweep import parse_seeds

    return parse_seeds(text)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-19")
    ap.add_argument("--out", type=Path, default=Path("docs/bench/shield"))
    ap.add_argument("--planners", default=",".join(PLANNERS))
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--summary-only", action="store_true")
    ap.add_argument("--summary-seeds", default=None, help="summarise only these seeds")
    args = ap.parse_args(argv)
    if not args.summary_only:
        seeds = _seeds(args.seeds)
        args.out.mkdir(parents=True, exist_ok=True)
        meta = {
            "command": f"python benchmarks/shield_sweep.py --seeds {args.seeds}",
            "commit": (git_commit() or "unknown"),
            "cpu": cpu_model(),
            "seeds": args.seeds,
            "nice": os.nice(0),
            "load_start": round(os.getloadavg()[0], 1),
        }
        (args.out / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
        run(seeds, args.out, tuple(args.planners.split(",")), tuple(args.scenarios.split(",")))
        meta["load_end"] = round(os.getloadavg()[0], 1)
        (args.out / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
    seeds = None if args.summary_seeds is None else _seeds(args.summary_seeds)
    if seeds is not None:
        meta_path = args.out / "meta.json"
        meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
        meta["summary_seeds"] = args.summary_seeds
        meta_path.write_text(json.dumps(meta, indent=1) + "\n")
    print(summary(args.out, seeds))


if __name__ == "__main__":
    main()
