"""Tables and figures of a scaling run: `write_report(out)`.

Writes into `<out>` (or `dest`): `levels.csv` (one row per cell, `analysis.level_rows`),
`fits.csv` (one power law per curve), `ratios.csv` (each planner's planning step over
sh-mpc's, same run), `env_step.csv` and `env_fits.csv`, `summary.md`
(the tables in markdown), and `plots/*.png` (`evaluation.scaling.plots`). Curves of an
earlier run can be carried along (`archive`; `evaluation.scaling.archive`): their rows
say where they came from (`source`; "[label]" after the success count in the tables).
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Any

from evaluation.machine import cpu_model
from evaluation.results_io import atomic_write_text
from evaluation.scaling.analysis import curves, env_fit_rows, fit_rows, level_rows, ratio_rows
from evaluation.scaling.archive import THIS_RUN, archived_levels, merge
from evaluation.scaling.envstep import load_levels


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(int(v))
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def _csv(rows: list[dict[str, Any]]) -> str:
    if not rows:
        return ""
    cols = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_fmt(r.get(c, "")) for c in cols])
    return buf.getvalue()


def _md_table(header: list[str], rows: list[list[Any]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(_fmt(v) for v in r) + " |" for r in rows]
    return out + [""]


def _fit_text(fits, axis, variant, scen, metric) -> str:
    f = next(
        (
            f
            for f in fits
            if (f["axis"], f["variant"], f["scenario"], f["metric"])
            == (axis, variant, scen, metric)
        ),
        None,
    )
    if f is None or not math.isfinite(f["exponent"]):
        return "n/a"
    if not math.isfinite(f["stderr"]):
        return f"{f['exponent']:.2f}"
    return f"{f['exponent']:.2f} ± {f['stderr']:.2f} [{f['ci95_low']:.2f}, {f['ci95_high']:.2f}]"


def _success(r) -> str:
    text = f"{r['success']}/{r['episodes']}" + (f" ({r['errors']} err)" if r["errors"] else "")
    src = r.get("source", THIS_RUN)
    return text if src == THIS_RUN else f"{text} [{src}]"


def _obstacle_section(groups, fits) -> list[str]:
    md = ["## Planning step against obstacle count", ""]
    md += ["Per planning step (ms), all steps of all seeds pooled per level: CPU = the planner"]
    md += ["thread's CPU time, wall = the harness's wall clock around `predict` (also counts the"]
    md += ["time other processes held the core). Exponent b of ms ∝ count^b: estimate ± s.e."]
    md += ["[95% CI].", ""]
    head = ["scenario", "planner", "obstacles", "success", "CPU p50", "CPU p95", "CPU max"]
    head += ["wall p50", "wall p95", "wall max"]
    rows, frows = [], []
    for (axis, v, s), lv in groups.items():
        if axis != "obstacles":
            continue
        for r in lv:
            rows.append(
                [s, v, r["n_obstacles"], _success(r)]
                + [r[f"plan_cpu_{t}"] for t in ("p50", "p95", "max")]
                + [r[f"plan_{t}"] for t in ("p50", "p95", "max")]
            )
        metrics = [f"plan_cpu_{t}" for t in ("p50", "p95", "max")] + ["plan_p50", "plan_p95"]
        frows.append([s, v] + [_fit_text(fits, axis, v, s, m) for m in metrics])
    if not rows:
        return []
    md += _md_table(head, rows)
    md += ["Exponents:", ""]
    fh = ["scenario", "planner", "b (CPU p50)", "b (CPU p95)", "b (CPU max)", "b (wall p50)"]
    md += _md_table(fh + ["b (wall p95)"], frows)
    return md


def _fit(fits, axis, variant, scen, metric):
    return next(
        (
            f
            for f in fits
            if (f["axis"], f["variant"], f["scenario"], f["metric"])
            == (axis, variant, scen, metric)
        ),
        None,
    )


def _pm(f) -> str:
    if f is None or not math.isfinite(f["exponent"]):
        return "n/a"
    if not math.isfinite(f["stderr"]):
        return f"{f['exponent']:.2f}"
    return f"{f['exponent']:.2f} ± {f['stderr']:.2f}"


def _claim_section(groups, fits) -> list[str]:
    """One line per obstacle curve: the sparsest and densest level and the exponents."""
    rows = []
    for (axis, v, s), lv in sorted(groups.items(), key=lambda kv: (kv[0][2], kv[0][1])):
        if axis != "obstacles" or not lv:
            continue
        a, b = lv[0], lv[-1]
        f50 = _fit(fits, axis, v, s, "plan_cpu_p50")
        f95 = _fit(fits, axis, v, s, "plan_cpu_p95")
        span = b["n_obstacles"] / a["n_obstacles"] if a["n_obstacles"] > 0 else math.nan
        grow = span ** f50["exponent"] if f50 is not None else math.nan
        ok = sum(r["success"] for r in lv)
        n = sum(r["episodes"] for r in lv)
        src = lv[0].get("source", THIS_RUN)
        rows.append(
            [s, v + ("" if src == THIS_RUN else f" [{src}]"), f"{_fmt(a['n_obstacles'])} → "
             f"{_fmt(b['n_obstacles'])} ({len(lv)} levels)",
             f"{a['plan_cpu_p50']:.1f} → {b['plan_cpu_p50']:.1f}",
             f"{a['plan_cpu_p95']:.1f} → {b['plan_cpu_p95']:.1f}",
             f"{a['plan_cpu_max']:.0f} → {b['plan_cpu_max']:.0f}",
             _pm(f50), _pm(f95), f"×{grow:.2f}" if math.isfinite(grow) else "n/a", f"{ok}/{n}"]
        )  # fmt: skip
    if not rows:
        return []
    md = ["## The paper's claim: obstacle count against planning step (CPU)", ""]
    md += ["Sparsest → densest level; b: exponent of ms ∝ count^b (± s.e.); growth: the fitted"]
    md += ["p50 factor over the range of counts, (max / min count)^b.", ""]
    head = ["scenario", "planner", "obstacles", "p50 ms", "p95 ms", "max ms", "b (p50)"]
    return md + _md_table(head + ["b (p95)", "growth (p50)", "success"], rows)


def _ratio_section(levels) -> list[str]:
    rows = ratio_rows(levels)
    if not rows:
        return []
    md = ["## Planning step over sh-mpc's, same run", ""]
    md += ["CPU p50 and p95 of each planner over sh-mpc's at the same level (rows of one run"]
    md += ["only); one column per obstacle level: p50 ratio / p95 ratio.", ""]
    out = []
    for scen in sorted({r["scenario"] for r in rows}):
        mine = [r for r in rows if r["scenario"] == scen]
        xs = sorted({r["x"] for r in mine})
        counts = {r["x"]: r["n_obstacles"] for r in mine}
        head = ["planner"] + [f"{_fmt(counts[x])} obst." for x in xs]
        table = []
        for v in dict.fromkeys(r["variant"] for r in mine):
            by_x = {r["x"]: r for r in mine if r["variant"] == v}
            cells = [
                f"{by_x[x]['plan_cpu_p50_ratio']:.2f} / {by_x[x]['plan_cpu_p95_ratio']:.2f}"
                if x in by_x
                else ""
                for x in xs
            ]
            table.append([v] + cells)
        out += [f"{scen}:", ""] + _md_table(head, table)
    return md + out


def _axis_section(groups, fits, axis, title, metrics) -> list[str]:
    sel = {k: v for k, v in groups.items() if k[0] == axis}
    if not sel:
        return []
    md = [f"## {title}", ""]
    head = ["scenario", "planner", "level", "success"] + [f"{m} p50 / p95" for m in metrics]
    rows, frows = [], []
    for (a, v, s), lv in sel.items():
        for r in lv:
            vals = [f"{_fmt(r[f'{m}_p50'])} / {_fmt(r[f'{m}_p95'])}" for m in metrics]
            rows.append([s, v, r["x"], _success(r)] + vals)
        frows.append([s, v] + [_fit_text(fits, a, v, s, f"{m}_p50") for m in metrics])
    md += _md_table(head, rows)
    md += ["Exponents of the p50 (ms ∝ level^b):", ""]
    md += _md_table(["scenario", "planner"] + [f"b ({m})" for m in metrics], frows)
    return md


def _gap_section(groups) -> list[str]:
    rows = [r for (a, _, _), lv in groups.items() if a == "gap" for r in lv]
    if not rows:
        return []
    md = ["## Smallest passable gap against SH order (NarrowGap, box width 1 m)", ""]
    md += ["Smallest gap with success >= 80% there and at every wider gap tested.", ""]
    return md + _md_table(
        ["SH degree L", "episodes", "successes", "threshold (m)"],
        [[r["x"], r["episodes"], r["success"], _threshold(r)] for r in rows],
    )


def _density(r: dict[str, Any]) -> str:
    return "default" if r["density"] is None else f"{r['density']:g}"


def _threshold(r: dict[str, Any]) -> str:
    t = r["gap_threshold_m"]
    return f"{t:g}" if math.isfinite(t) else f"none up to {r.get('gap_widest_m', math.nan):g}"


def _env_section(env, env_fits) -> list[str]:
    if not env:
        return []
    md = ["## Env step time (PyBullet env and batched env)", ""]
    md += ["Per call (`step` of all worlds) and per world (call / worlds), ms; CPU = process"]
    md += ["CPU time (one numba thread for the batched env), wall = its clock.", ""]
    rows = [
        [r["backend"], r["worlds"], r["scenario"], _density(r), r["n_obstacles"], r["n_rays"]]
        + [r["step_cpu_ms"]["p50"], r["world_step_cpu_ms"]["p50"]]
        + [r["world_step_cpu_ms"]["p95"], r["world_step_wall_ms"]["p50"]]
        for r in sorted(
            env,
            key=lambda r: (r["backend"], r["worlds"], r["scenario"], r["n_rays"], r["n_obstacles"]),
        )
    ]
    head = ["backend", "worlds", "scenario", "density", "obstacles", "rays", "CPU p50 / call"]
    head += ["CPU p50 / world", "CPU p95 / world", "wall p50 / world"]
    md += _md_table(head, rows)
    frows = [
        [
            f["backend"],
            f["worlds"],
            f["scenario"],
            f["x"],
            f["metric"],
            _fit_text([dict(f, axis="env", variant="")], "env", "", f["scenario"], f["metric"]),
        ]
        for f in env_fits
    ]
    return md + _md_table(["backend", "worlds", "scenario", "against", "metric", "exponent"], frows)


def write_report(
    out_dir: str | os.PathLike,
    dest: str | os.PathLike | None = None,
    archive: str | os.PathLike | None = None,
    archive_label: str = "archive",
) -> Path:
    """Write the tables and plots of the run in `out_dir` into `dest` (default out_dir).

    archive: an earlier run's `levels.csv`; its curves that this run lacks are added
    (`evaluation.scaling.archive.merge`), with `source` = `archive_label`.
    """
    from evaluation.scaling import plots

    out = Path(out_dir)
    dest = Path(dest) if dest is not None else out
    levels = level_rows(out)
    if archive is not None:
        levels = merge(levels, archived_levels(archive, archive_label))
    fits = fit_rows(levels)
    env = load_levels(out / "env_step")
    env_fits = env_fit_rows(env)
    groups = curves(levels)
    atomic_write_text(dest / "levels.csv", _csv(levels))
    atomic_write_text(dest / "fits.csv", _csv(fits))
    atomic_write_text(dest / "env_step.csv", _csv([_flat(r) for r in env]))
    atomic_write_text(dest / "env_fits.csv", _csv(env_fits))
    atomic_write_text(dest / "ratios.csv", _csv(ratio_rows(levels)))
    figs = plots.plot_obstacles(groups, dest / "plots") + plots.plot_axes(groups, dest / "plots")
    env_png = plots.plot_env(env, dest / "plots")
    figs += [env_png] if env_png else []
    md = ["# Scaling benchmark", "", f"Machine: {cpu_model()}, {os.cpu_count()} CPUs.", ""]
    md += _claim_section(groups, fits)
    md += _ratio_section(levels)
    md += _obstacle_section(groups, fits)
    md += _axis_section(
        groups,
        fits,
        "rays",
        "SH fit, erosion and success against lidar rays",
        ["erosion_cpu", "sh_fit_cpu", "plan_cpu", "plan"],
    )
    md += _axis_section(
        groups,
        fits,
        "sh_order",
        "Against SH degree L",
        ["erosion_cpu", "sh_fit_cpu", "solve_cpu", "plan_cpu"],
    )
    md += _gap_section(groups)
    md += _axis_section(
        groups,
        fits,
        "horizon",
        "Against horizon knots (fixed horizon length)",
        ["solve_cpu", "plan_cpu", "solve", "plan"],
    )
    md += _env_section(env, env_fits)
    md += [f"![{p.stem}](plots/{p.name})" for p in figs] + [""]
    atomic_write_text(dest / "summary.md", "\n".join(md))
    return dest / "summary.md"


def _flat(r: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for k, v in r.items():
        if isinstance(v, dict):
            out.update({f"{k}_{kk}": vv for kk, vv in v.items()})
        else:
            out[k] = v
    return out
