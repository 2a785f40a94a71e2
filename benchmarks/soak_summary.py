"""Summarise `benchmarks/soak.py --log` files (one JSON line per episode) as markdown.

    .venv/bin/python benchmarks/soak_summary.py docs/bench/soak_calibrated/episodes_*.jsonl \
        [--out docs/bench/soak_calibrated/summary.md]

Reads every line of every file (an episode index seen twice, from a resumed run, counts once:
the last line wins) and reports: episodes and commits; faulted episodes and how many
triggered; collisions and errors, each with scenario and seed; the minimum clearance;
outcomes per scenario without faults and per fault kind; episodes whose flown position left
its planned region (count and worst margin, m). An episode whose `run_episode` raised is not
in the log (the soak prints its traceback to stderr): check the soak's own output for
"Traceback" too.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter, defaultdict
from pathlib import Path


def load(paths: list[Path]) -> dict[int, dict]:
    """Episodes by index from JSON-lines logs (later lines replace earlier ones)."""
    rows: dict[int, dict] = {}
    for path in paths:
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError as exc:  # a line cut by a kill: say where
                raise SystemExit(f"{path}:{n}: not JSON ({exc})") from exc
            rows[int(row["episode"])] = row
    return rows


def summary(rows: dict[int, dict]) -> str:
    eps = list(rows.values())
    commits = Counter(r.get("commit", "?") for r in eps)
    faulted = [r for r in eps if r["fault"]]
    collisions = [r for r in eps if r["collision"]]
    errors = [r for r in eps if r["error"]]
    clean = defaultdict(Counter)
    by_fault = defaultdict(Counter)
    for r in eps:
        (by_fault[r["fault"]] if r["fault"] else clean[r["scenario"]])[r["outcome"]] += 1
    left = [r for r in eps if r["region_violations"]]
    left_clean = [r for r in left if not r["fault"]]
    lo, hi = min(rows), max(rows)
    lines = [
        f"**{len(eps):,} episodes** (indices {lo}-{hi}, "
        f"{hi - lo + 1 - len(eps)} missing in that range), commits "
        + ", ".join(f"{c} ({n})" for c, n in commits.most_common())
        + f"; **{len(faulted):,} with a fault** "
        f"({sum(bool(r['triggered']) for r in faulted):,} triggered); "
        f"**{len(collisions)} collisions, {len(errors)} errors**; min clearance "
        f"{min(r['min_clearance_m'] for r in eps):.3f} m.",
        "",
        "| scenario (no fault) | episodes | " + " | ".join(OUTCOMES) + " |",
        "|---|---|" + "---|" * len(OUTCOMES),
    ]
    for name, c in clean.items():
        lines.append(
            f"| {name} | {sum(c.values())} | " + " | ".join(str(c[k]) for k in OUTCOMES) + " |"
        )
    lines += [
        "",
        "| fault | episodes | " + " | ".join(OUTCOMES) + " |",
        "|---|---|" + "---|" * len(OUTCOMES),
    ]
    for name, c in sorted(by_fault.items()):
        lines.append(
            f"| {name} | {sum(c.values())} | " + " | ".join(str(c[k]) for k in OUTCOMES) + " |"
        )
    worst = min((r["min_region_margin_m"] for r in left), default=float("nan"))
    worst_clean = min((r["min_region_margin_m"] for r in left_clean), default=float("nan"))
    lines += [
        "",
        f"Flown position outside its planned region: {len(left)} episodes, "
        f"{sum(r['region_violations'] for r in left)} steps, worst {100 * worst:.1f} cm; "
        f"without faults {len(left_clean)} episodes, worst {100 * worst_clean:.1f} cm.",
    ]
    for title, sel in (("Collisions", collisions), ("Errors", errors)):
        if sel:
            lines += ["", f"{title}:", ""]
            lines += [
                f"- {r['scenario']} seed {r['episode']} ({r['planner']}): {r['error']}" for r in sel
            ]
    return "\n".join(lines) + "\n"


OUTCOMES = ("success", "collision", "stuck", "timeout", "other")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("logs", type=Path, nargs="+", help="soak.py --log files (JSON lines)")
    ap.add_argument("--out", type=Path, default=None, help="also write the markdown here")
    args = ap.parse_args(argv)
    text = summary(load(args.logs))
    print(text, end="")
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
