"""Log-log figures of a scaling run, each curve labelled with its fitted exponent ± s.e.

- `obstacles_<scenario>.png`: planning step p50 / p95 / max (wall ms) against obstacle
  count, one line per planner variant (lidar-source variants dashed), and success rate.
- `rays.png`, `sh_order.png`, `horizon.png`: the SH erosion / fit, solve and planning
  times against rays, SH degree L and horizon knots, and closed-loop success; `sh_order.png`
  also has the smallest passable NarrowGap gap against L.
- `env_step.png`: env step time per world against obstacle count and rays, PyBullet and
  batched env.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import FuncFormatter, LogLocator, NullLocator  # noqa: E402

from evaluation.scaling.fit import power_law  # noqa: E402


def _color_map(names: list[str]) -> dict[str, Any]:
    base = list(dict.fromkeys(n.split("@")[0] for n in names))
    cmap = plt.get_cmap("tab10")
    return {n: cmap(base.index(n.split("@")[0]) % 10) for n in names}


def _tag(rows: list[dict[str, Any]]) -> str:
    """ " [label]" for a curve carried from an earlier run (`evaluation.scaling.archive`)."""
    src = rows[0].get("source", "this run") if rows else "this run"
    return "" if src in ("this run", "") else f" [{src}]"


def _style(name: str) -> str:
    return "--" if name.endswith("@lidar") else "-"


def _loglog(ax, x, y, label: str, color, ls: str = "-", marker: str = "o") -> None:
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if not ok.any():
        return
    f = power_law(x[ok], y[ok])
    ax.loglog(x[ok], y[ok], marker=marker, ls=ls, color=color, label=f"{label}: {f.text()}")
    if np.isfinite(f.exponent):  # the fitted power law, faint, behind the data
        xl = np.geomspace(x[ok].min(), x[ok].max(), 20)
        ax.loglog(xl, f.predict(xl), color=color, lw=5, alpha=0.15, solid_capstyle="round")
    _plain_ticks(ax)


_PLAIN = FuncFormatter(lambda v, _pos: f"{v:g}")


def _plain_ticks(ax) -> None:
    """Log axes labelled 2, 5, 10, 20 ... instead of 2x10^0 (easier to read off)."""
    for axis in (ax.xaxis, ax.yaxis):
        if axis.get_scale() == "log":
            axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(_PLAIN)
            axis.set_minor_formatter(FuncFormatter(lambda v, _pos: ""))


def _finish(ax, xlabel: str, ylabel: str, title: str, log: bool = True) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, which="both" if log else "major")
    ax.legend(fontsize=7)


def _success(ax, groups, color_of, xcol: str, xlabel: str, log_x: bool = True) -> None:
    for name, rows in groups.items():
        x = np.array([r[xcol] for r in rows], float)
        rate = np.array([r["success_rate"] for r in rows], float)
        lo = np.array([r["success_ci_low"] for r in rows], float)
        hi = np.array([r["success_ci_high"] for r in rows], float)
        ax.plot(x, rate, marker="o", ls=_style(name), color=color_of(name), label=name)
        ax.fill_between(x, lo, hi, color=color_of(name), alpha=0.04)
    if log_x:
        ax.set_xscale("log")
        _plain_ticks(ax)
    ax.set_ylim(-0.03, 1.03)
    _finish(ax, xlabel, "success rate (95% Wilson band)", "closed-loop success", log=False)


def _save(fig, path: Path, dpi: int = 100) -> Path:
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_obstacles(curves: dict, out: Path) -> list[Path]:
    paths = []
    scenarios = sorted({s for (a, _, s) in curves if a == "obstacles"})
    for scen in scenarios:
        groups = {v: rows for (a, v, s), rows in curves.items() if a == "obstacles" and s == scen}
        colors = _color_map(list(groups))
        fig, axes = plt.subplots(2, 4, figsize=(20, 9.2))
        for row, (metric, clock) in enumerate((("plan_cpu", "CPU"), ("plan", "wall"))):
            for ax, stat in zip(axes[row, :3], ("p50", "p95", "max"), strict=True):
                for v, rows in groups.items():
                    x = [r["n_obstacles"] for r in rows]
                    y = [r[f"{metric}_{stat}"] for r in rows]
                    _loglog(ax, x, y, v + _tag(rows), colors[v], _style(v))
                ylabel = f"planning step (ms, {clock})"
                _finish(ax, "obstacles in the scenario", ylabel, f"{scen}: {clock} {stat}")
        _success(axes[0, 3], groups, colors.get, "n_obstacles", "obstacles in the scenario")
        axes[1, 3].axis("off")
        axes[1, 3].text(
            0,
            0.5,
            "CPU: the planner thread's CPU time\n(robust to other load).\n"
            "wall: the harness's clock around predict()\n(counts time other processes\n"
            "held the core on the shared machine).\nDashed: lidar-clustered obstacles.",
            fontsize=10,
            va="center",
        )
        fig.suptitle(f"{scen}: planning time against obstacle count (label: exponent ± s.e.)")
        paths.append(_save(fig, out / f"obstacles_{scen.lower()}.png", dpi=80))  # 8 panels
    return paths


def _axis_figure(curves, axis: str, metrics, xlabel: str, out: Path, gap_rows=None) -> Path:
    groups = {(v, s): rows for (a, v, s), rows in curves.items() if a == axis}
    names = [f"{v} / {s}" for v, s in groups]
    colors = _color_map(names)
    n = len(metrics) + 1 + (gap_rows is not None)
    fig, axes = plt.subplots(1, n, figsize=(4.6 * n, 4.4))
    for ax, (metric, title) in zip(axes, metrics, strict=False):
        for (v, s), rows in groups.items():
            name = f"{v} / {s}"
            x = [r["x"] for r in rows]
            for stat, ls, mk in (("p50", "-", "o"), ("p95", ":", "^")):
                y = [r[f"{metric}_{stat}"] for r in rows]
                _loglog(ax, x, y, f"{name}{_tag(rows)} {stat}", colors[name], ls, mk)
        _finish(ax, xlabel, "ms", title)
    ax_s = axes[len(metrics)]
    _success(ax_s, {f"{v} / {s}": r for (v, s), r in groups.items()}, colors.get, "x", xlabel)
    levels = sorted({r["x"] for rows in groups.values() for r in rows})
    for ax in axes[: len(metrics) + 1]:  # the levels themselves as x ticks
        ax.set_xticks(levels)
        ax.xaxis.set_major_formatter(_PLAIN)
        ax.xaxis.set_minor_locator(NullLocator())
    if gap_rows is not None:
        ax = axes[-1]
        x = np.array([r["x"] for r in gap_rows], float)
        th = np.array([r["gap_threshold_m"] for r in gap_rows], float)
        ax.plot(x, th, "o-", color="k", label="threshold (success >= 80% from there up)")
        widest = max((r.get("gap_widest_m", np.nan) for r in gap_rows), default=np.nan)
        none = ~np.isfinite(th)
        if none.any() and np.isfinite(widest):
            ax.plot(
                x[none],
                np.full(none.sum(), widest),
                "^",
                mfc="none",
                mec="k",
                ms=10,
                label="none up to the widest gap tested",
            )
        ax.set_ylim(0, (widest if np.isfinite(widest) else 1.0) * 1.1)
        _finish(ax, xlabel, "smallest gap passed reliably (m)", "NarrowGap (box 1 m)", log=False)
    return _save(fig, out / f"{axis}.png")


def plot_axes(curves: dict, out: Path) -> list[Path]:
    paths = []
    if any(a == "rays" for a, _, _ in curves):
        metrics = [
            ("erosion_cpu", "SH erosion (CPU)"),
            ("sh_fit_cpu", "SH fit, QP (CPU)"),
            ("plan_cpu", "planning step (CPU)"),
        ]
        paths.append(_axis_figure(curves, "rays", metrics, "lidar rays", out))
    if any(a == "sh_order" for a, _, _ in curves):
        metrics = [
            ("erosion_cpu", "SH erosion (CPU)"),
            ("sh_fit_cpu", "SH fit, QP (CPU)"),
            ("solve_cpu", "MPC solve (CPU)"),
        ]
        gap = next((rows for (a, _, _), rows in curves.items() if a == "gap"), None)
        paths.append(_axis_figure(curves, "sh_order", metrics, "SH degree L", out, gap))
    if any(a == "horizon" for a, _, _ in curves):
        metrics = [("solve_cpu", "MPC solve (CPU)"), ("plan_cpu", "planning step (CPU)")]
        paths.append(_axis_figure(curves, "horizon", metrics, "horizon knots", out))
    return paths


def plot_env(env: list[dict[str, Any]], out: Path) -> Path | None:
    """Per-world env step CPU p50 against obstacles and rays, a line per backend, worlds
    per call and scenario (scenarios by line style)."""
    if not env:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    backends = sorted({(r.get("backend", "pybullet"), int(r.get("worlds", 1))) for r in env})
    names = [f"{b} x{w}" if b != "pybullet" else b for b, w in backends]
    colors = _color_map(names)
    scen = sorted({r["scenario"] for r in env})
    styles = dict(zip(scen, ("-", "--", ":", "-."), strict=False))
    for (b, w), name in zip(backends, names, strict=True):
        mine = [r for r in env if (r.get("backend", "pybullet"), int(r.get("worlds", 1))) == (b, w)]
        for s in scen:
            dens = sorted(
                (r for r in mine if r["scenario"] == s and r["density"] is not None),
                key=lambda r: r["n_obstacles"],
            )
            rays = sorted(
                (r for r in mine if r["scenario"] == s and r["density"] is None),
                key=lambda r: r["n_rays"],
            )
            for rows, ax, xcol in ((dens, axes[0], "n_obstacles"), (rays, axes[1], "n_rays")):
                x = [r[xcol] for r in rows]
                y = [r["world_step_cpu_ms"]["p50"] for r in rows]
                _loglog(ax, x, y, f"{name} {s}", colors[name], styles.get(s, "-"))
    ylabel = "env step per world (ms, process CPU, p50)"
    _finish(axes[0], "obstacles in the scenario", ylabel, "1024 rays")
    _finish(axes[1], "lidar rays", ylabel, "default density")
    rays = sorted({r["n_rays"] for r in env if r["density"] is None})
    if rays:  # the ray counts themselves as ticks
        axes[1].set_xticks(rays)
        axes[1].xaxis.set_major_formatter(_PLAIN)
        axes[1].xaxis.set_minor_locator(NullLocator())
    fig.suptitle(
        "Env step per world (24 physics steps + 1 lidar scan): PyBullet env, batched env "
        "(x worlds per call)"
    )
    return _save(fig, out / "env_step.png")
