"""Sweeps: every planner on every scenario and seed, resumable, on local processes or Ray.

- The episode list is the product planners x scenarios x seeds (`episode_list`).
- Resume: episodes whose (planner, scenario, seed) already has a row in
  `DIR/episodes.csv` are skipped, so rerunning a killed command finishes it.
- Only the sweep's own process writes results: a trajectory .npz (atomic rename),
  then the episode's CSV row (one appended line + fsync). A kill loses at most the
  episodes in flight.
- Backends: "local" runs K worker processes (each keeps its own env and planner,
  see `RolloutConfig.reuse`); `workers=0` runs in this process (for debugging;
  no wall-clock timeout). "ray" runs each episode as a Ray task.
- Failure isolation: a planner or env that raises, an episode past its wall-clock
  timeout, or a worker that dies becomes a row with `error` set; the sweep goes on.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import multiprocessing as mp
import os
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any

from evaluation.metrics import EpisodeResult
from evaluation.plugins import ensure_planner, ensure_scenario
from evaluation.results_io import (
    CsvAppender,
    atomic_write_text,
    completed_keys,
    read_episodes,
    save_trajectory,
    trajectory_path,
)
from evaluation.rollout import RolloutConfig, ScenarioRef, run_episode
from evaluation.variants import PlannerVariant, config_hash


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode to run: picklable plain data.

    planner: a registered planner name or an import path `module:factory`; label: the
    row's label (default: `planner`), unique per configuration in a sweep directory.
    """

    planner: str
    scenario: ScenarioRef
    seed: int
    config: RolloutConfig = field(default_factory=RolloutConfig)
    label: str = ""

    @property
    def row_label(self) -> str:
        return self.label or self.planner

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.row_label, self.scenario.label, int(self.seed))

    def config_record(self) -> dict[str, Any]:
        """What configures this label's episodes: the planner, the rollout settings and the
        planner config. For a planner registered with a config class that is the full
        config the overrides resolve to (`planners.config_of`; so `sh.order=4` given
        explicitly hashes like the default 4, and a changed default changes the hash);
        otherwise the overrides as given."""
        rec = {"planner": self.planner, **_config_record(self.config)}
        overrides = json.dumps(self.config.planner_config, sort_keys=True, default=str)
        resolved = resolved_config(self.planner, overrides)
        if resolved is not None:
            del rec["planner_config"]
            rec["resolved"] = resolved
        return rec

    @property
    def config_hash(self) -> str:
        return config_hash(self.config_record())


@functools.lru_cache(maxsize=64)
def resolved_config(planner: str, overrides_json: str) -> Any:
    """`planners.config_of(planner, **overrides)` as plain JSON data; None for a planner
    without a config class, one not registered in this process, or bad overrides (which
    the up-front validation reports)."""
    import planners

    if planner not in planners.registered():
        return None
    try:
        cfg = planners.config_of(planner, **json.loads(overrides_json))
    except Exception:
        return None
    if cfg is None or not dataclasses.is_dataclass(cfg):
        return None
    return json.loads(json.dumps(dataclasses.asdict(cfg), sort_keys=True, default=str))


EpisodeFn = Callable[[EpisodeSpec], EpisodeResult]


def run_spec(spec: EpisodeSpec) -> EpisodeResult:
    """The default episode function: `run_episode` on the spec's fields.

    Registers the spec's plug-ins first (entry points, import paths), since a spawned
    worker or a Ray task starts with only the built-in planners and scenarios.
    """
    ensure_planner(spec.planner)
    ensure_scenario(spec.scenario.plugin)
    return run_episode(spec.scenario, spec.planner, spec.seed, spec.config)


def episode_list(
    planners: Sequence[str | PlannerVariant],
    scenarios: Sequence[ScenarioRef],
    seeds: Iterable[int],
    config: RolloutConfig | dict[str, RolloutConfig] | None = None,
) -> list[EpisodeSpec]:
    """planners x scenarios x seeds, ordered scenario, planner, seed (keeps worker caches warm).

    `planners` are names or `PlannerVariant`s (label, name, overrides; the overrides are
    merged over the config's `planner_config`). `config` may be one RolloutConfig for all
    planners or a dict label -> config.
    """
    seeds = list(dict.fromkeys(int(s) for s in seeds))
    variants = [p if isinstance(p, PlannerVariant) else PlannerVariant(p, p) for p in planners]
    out = []
    for sc in scenarios:
        for v in variants:
            cfg = config.get(v.label, RolloutConfig()) if isinstance(config, dict) else config
            cfg = cfg or RolloutConfig()
            if v.overrides:
                cfg = dataclasses.replace(cfg, planner_config={**cfg.planner_config, **v.overrides})
            label = "" if v.label == v.name else v.label
            out.extend(EpisodeSpec(v.name, sc, s, cfg, label) for s in seeds)
    return out


def parse_seeds(text: str) -> list[int]:
    """ "0-49" -> 0..49 inclusive; "0,3,7"; mixtures like "0-4,10". Order kept, no repeats."""
    seeds: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        lo, sep, hi = part.partition("-")
        try:
            if sep and lo:
                a, b = int(lo), int(hi)
                if b < a:
                    raise ValueError
                seeds.extend(range(a, b + 1))
            else:
                seeds.append(int(part))
        except ValueError:
            raise ValueError(
                f"bad seed range {part!r} in {text!r}; use e.g. 0-49 or 0,3,7"
            ) from None
    if not seeds:
        raise ValueError(f"no seeds in {text!r}")
    return list(dict.fromkeys(seeds))


def safe_call(episode_fn: EpisodeFn, spec: EpisodeSpec) -> EpisodeResult:
    """Run one episode; an exception becomes a failed row naming it and where it came from.

    The row gets the spec's label and config hash either way. The message is kept whole.
    """
    try:
        result = episode_fn(spec)
    except Exception as exc:
        frames = traceback.extract_tb(exc.__traceback__)
        where = f" (at {Path(frames[-1].filename).name}:{frames[-1].lineno} in {frames[-1].name})"
        msg = f"{type(exc).__name__}: {exc}" + (where if frames else "")
        result = EpisodeResult.failed(spec.planner, spec.scenario.label, spec.seed, msg)
    return _stamp(result, spec)


def _stamp(result: EpisodeResult, spec: EpisodeSpec) -> EpisodeResult:
    result.label = spec.row_label
    result.config_hash = spec.config_hash
    return result


@dataclass
class SweepReport:
    """What a `run_sweep` call did."""

    total: int = 0  # episodes in the list
    skipped: int = 0  # already in episodes.csv
    ran: int = 0
    successes: int = 0
    errors: int = 0
    wall_s: float = 0.0


class _Recorder:
    """Writes results (trajectory first, then the CSV row) and drives the progress bar."""

    def __init__(
        self,
        out_dir: Path,
        csv: CsvAppender,
        n_todo: int,
        report: SweepReport,
        progress: bool,
        field_metrics: bool = True,
    ):
        self.out_dir = out_dir
        self.references = None
        if field_metrics:  # imported here: workers never need scipy.sparse / ndimage
            from evaluation.field_metrics import ReferenceCache

            self.references = ReferenceCache(out_dir / "reference_paths.json")
        self.csv = csv
        self.report = report
        self.bar = None
        if progress:
            from tqdm import tqdm

            self.bar = tqdm(total=n_todo, unit="ep", desc="episodes", dynamic_ncols=True)

    def __call__(self, result: EpisodeResult) -> None:
        if self.references is not None:
            from evaluation.field_metrics import add_field_metrics

            add_field_metrics(result, self.references)
        if result.trajectory:
            path = trajectory_path(self.out_dir, result.label, result.scenario, result.seed)
            save_trajectory(path, result.trajectory)
        self.csv.append(result)
        r = self.report
        r.ran += 1
        r.successes += bool(result.success)
        r.errors += bool(result.error)
        if self.bar is not None:
            self.bar.set_postfix(successes=r.successes, errors=r.errors, refresh=False)
            self.bar.update(1)

    def close(self) -> None:
        self.csv.close()
        if self.bar is not None:
            self.bar.close()


def run_sweep(
    episodes: Sequence[EpisodeSpec],
    out_dir: str | os.PathLike,
    *,
    workers: int = 1,
    backend: str = "local",
    ray_address: str | None = None,
    episode_timeout_s: float | None = 600.0,
    episode_fn: EpisodeFn = run_spec,
    progress: bool = True,
    field_metrics: bool = True,
) -> SweepReport:
    """Run the episodes not yet in `out_dir/episodes.csv`; see the module docstring.

    `episode_fn` must be a picklable module-level function (tests pass a trivial one).
    `episode_timeout_s` is wall-clock time per episode, counted from when a worker
    takes it (including building the env and planner on its first episode).
    `field_metrics`: fill in the field's metrics (`evaluation.field_metrics`) from each
    episode's trajectory in this process (cached per scenario and seed).
    """
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    if workers < 0:
        raise ValueError(f"workers must be >= 0, got {workers}")
    keys = [e.key for e in episodes]
    if len(set(keys)) != len(keys):
        raise ValueError(
            "the episode list holds the same (label, scenario, seed) twice; give each "
            "planner variant its own label (LABEL=name:key=value)"
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    report = SweepReport(total=len(episodes))
    csv = CsvAppender(out / "episodes.csv")  # creates the file, or drops a cut-off last row
    try:
        _check_manifest(out / "sweep_config.json", episodes)
        _check_row_hashes(out / "episodes.csv", episodes)
    except ValueError:
        csv.close()
        raise
    done = completed_keys(out / "episodes.csv")
    todo = [e for e in episodes if e.key not in done]
    report.skipped = len(episodes) - len(todo)
    recorder = _Recorder(out, csv, len(todo), report, progress, field_metrics)
    try:
        if not todo:
            pass
        elif backend == "ray":
            _run_ray(todo, recorder, workers, ray_address, episode_timeout_s, episode_fn)
        elif workers == 0:
            for spec in todo:
                recorder(safe_call(episode_fn, spec))
        else:
            _run_local(todo, recorder, workers, episode_timeout_s, episode_fn)
    finally:
        recorder.close()
    report.wall_s = time.monotonic() - t0
    return report


def _config_record(cfg: RolloutConfig) -> dict[str, Any]:
    """The parts of a RolloutConfig that change results (not `reuse` or `render`)."""
    return json.loads(
        json.dumps(
            {
                "planner_config": cfg.planner_config,
                "time_limit_s": cfg.time_limit_s,
                "stuck": dataclasses.asdict(cfg.stuck),
            },
            sort_keys=True,
            default=str,
        )
    )


def _check_manifest(path: Path, episodes: Sequence[EpisodeSpec]) -> None:
    """Refuse to resume a directory with a different config for the same label.

    Resuming skips episodes by (label, scenario, seed) only, so mixing configs in one
    episodes.csv would silently mix results; DIR/sweep_config.json records each label's
    planner, config and its hash.
    """
    old = json.loads(path.read_text()) if path.is_file() else {}
    new = dict(old)
    for e in episodes:
        rec = {"config_hash": e.config_hash, **e.config_record()}
        have = new.setdefault(e.row_label, rec)
        if have != rec:
            raise ValueError(
                f"{path.parent} already holds episodes of {e.row_label!r} run with config "
                f"{have}, not {rec}; use another --out directory, another label, or the same "
                "settings"
            )
    if new != old:
        atomic_write_text(path, json.dumps(new, indent=2, sort_keys=True) + "\n")


def _check_row_hashes(csv_path: Path, episodes: Sequence[EpisodeSpec]) -> None:
    """Every finished row of a label in this sweep must carry that label's config hash."""
    want = {e.row_label: e.config_hash for e in episodes}
    for r in read_episodes(csv_path):
        h = want.get(r["label"])
        if h is not None and r["config_hash"] != h:
            raise ValueError(
                f"{csv_path} holds rows of {r['label']!r} with config hash {r['config_hash']!r}, "
                f"this sweep's config of {r['label']!r} hashes to {h!r}; use another --out "
                "directory or another label"
            )


# ---------------------------------------------------------------- local processes


def _worker_main(conn, episode_fn: EpisodeFn) -> None:
    """Worker loop: receive (index, spec), send (index, result); stop on None or EOF."""
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            break
        if msg is None:
            break
        idx, spec = msg
        result = safe_call(episode_fn, spec)
        try:
            conn.send((idx, result))
        except (BrokenPipeError, OSError):  # the sweep process is gone
            break


# the thread pools a worker's libraries size from the environment at import: torch and
# OpenMP, OpenBLAS, MKL, numba
THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def worker_thread_env(workers: int) -> dict[str, str]:
    """The thread counts a spawned worker starts with: the cores shared out among `workers`
    (at least 1 each), for every variable of `THREAD_ENV` the caller has not set itself.
    Two workers on two cores that each start a two-thread pool (torch does by default)
    oversubscribe the machine: a policy's 0.5 ms forward pass then measured ~15 ms."""
    n = str(max(1, (os.cpu_count() or 1) // max(1, int(workers))))
    return {k: n for k in THREAD_ENV if k not in os.environ}


class _Slot:
    def __init__(self, ctx, episode_fn: EpisodeFn, thread_env: dict[str, str] | None = None):
        self.ctx, self.episode_fn = ctx, episode_fn
        self.thread_env = dict(thread_env or {})
        self.proc = None
        self.conn = None
        self.task: tuple[int, EpisodeSpec, float] | None = None

    def start(self) -> None:
        parent, child = self.ctx.Pipe()
        self.proc = self.ctx.Process(
            target=_worker_main, args=(child, self.episode_fn), daemon=True
        )
        # a spawned interpreter inherits the environment at its start: set the thread
        # counts just for that moment
        saved = {k: os.environ.get(k) for k in self.thread_env}
        os.environ.update(self.thread_env)
        try:
            self.proc.start()
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        child.close()
        self.conn = parent

    def assign(self, idx: int, spec: EpisodeSpec) -> None:
        if self.proc is None or not self.proc.is_alive():
            self.start()
        self.conn.send((idx, spec))
        self.task = (idx, spec, time.monotonic())

    def kill(self) -> None:
        if self.proc is not None:
            self.proc.kill()
            self.proc.join(5)
        if self.conn is not None:
            self.conn.close()
        self.proc = self.conn = None

    def stop(self) -> None:
        if self.proc is None:
            return
        try:
            self.conn.send(None)
        except (OSError, ValueError):
            pass
        self.proc.join(5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(5)
        self.conn.close()
        self.proc = self.conn = None


def _failed(spec: EpisodeSpec, why: str) -> EpisodeResult:
    return _stamp(EpisodeResult.failed(spec.planner, spec.scenario.label, spec.seed, why), spec)


def _run_local(todo, record, workers: int, timeout_s: float | None, episode_fn) -> None:
    # spawn: a fresh interpreter per worker, so no physics client or solver state is
    # inherited from the parent through fork
    ctx = mp.get_context("spawn")
    n = min(workers, len(todo))
    slots = [_Slot(ctx, episode_fn, worker_thread_env(n)) for _ in range(n)]
    queue = deque(enumerate(todo))
    try:
        while queue or any(s.task for s in slots):
            for s in slots:
                if s.task is None and queue:
                    s.assign(*queue.popleft())
            busy = [s for s in slots if s.task]
            wait([s.conn for s in busy] + [s.proc.sentinel for s in busy], timeout=0.25)
            for s in busy:
                _poll_slot(s, record, timeout_s)
    finally:
        for s in slots:
            s.stop()


def _poll_slot(s: _Slot, record, timeout_s: float | None) -> None:
    idx, spec, started = s.task
    try:
        if s.conn.poll():
            got_idx, result = s.conn.recv()
            if got_idx != idx:  # cannot happen with one task per worker; be loud if it does
                raise RuntimeError(f"worker answered task {got_idx}, expected {idx}")
            s.task = None
            record(result)
            return
    except (EOFError, OSError):
        pass  # the worker died mid-send: handled below
    if not s.proc.is_alive() or s.conn.closed:
        code = s.proc.exitcode
        s.kill()
        s.task = None
        record(_failed(spec, f"worker died (exit code {code})"))
    elif timeout_s is not None and time.monotonic() - started > timeout_s:
        s.kill()
        s.task = None
        record(_failed(spec, f"episode timeout: exceeded {timeout_s:g} s wall clock"))


# ---------------------------------------------------------------- Ray


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ImportError(
            "the ray backend needs Ray: pip install 'sh-gym[ray]' (or pip install ray)"
        ) from None
    return ray


def _run_ray(todo, record, workers, address, timeout_s, episode_fn) -> None:
    ray = _import_ray()
    started_here = False
    if not ray.is_initialized():
        address = address or os.environ.get("RAY_ADDRESS") or None
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address is None and workers:
            kwargs["num_cpus"] = workers
        ray.init(address=address, **kwargs)
        started_here = True
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(safe_call)
        limit = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        queue = deque(todo)
        pending: dict[Any, tuple[EpisodeSpec, float]] = {}
        while queue or pending:
            while queue and len(pending) < limit:
                spec = queue.popleft()
                pending[remote.remote(episode_fn, spec)] = (spec, time.monotonic())
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.25)
            for ref in ready:
                spec, _t = pending.pop(ref)
                try:
                    record(ray.get(ref))
                except Exception as exc:  # worker crashed, task cancelled, ...
                    record(_failed(spec, f"ray task failed: {type(exc).__name__}: {exc}"))
            if timeout_s is not None:
                now = time.monotonic()
                for ref, (spec, t) in list(pending.items()):
                    if now - t > timeout_s:
                        ray.cancel(ref, force=True)
                        del pending[ref]
                        record(
                            _failed(spec, f"episode timeout: exceeded {timeout_s:g} s wall clock")
                        )
    finally:
        if started_here:
            ray.shutdown()
