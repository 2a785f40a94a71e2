"""Crash-safe results files: episodes.csv rows and per-episode trajectory .npz files.

episodes.csv is only ever appended to, one whole row per `os.write` on an
O_APPEND descriptor, followed by fsync; the header is created atomically
(write a temporary file, fsync, rename). A process killed at any point therefore
leaves either a complete row or, at worst, an incomplete last line with no
newline; `read_episodes` drops such a line and `CsvAppender` truncates it
before appending, so the file never holds a corrupt row.
"""

from __future__ import annotations

import csv
import io
import os
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.metrics import (
    ADDED_COLUMNS,
    CSV_COLUMNS,
    METRIC_COLUMNS,
    EpisodeResult,
    format_value,
    parse_value,
)


class ResultsFileError(RuntimeError):
    """episodes.csv exists but does not have this version's schema."""


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write `data` to `path` so readers see the old file or the whole new one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def _csv_line(values: Iterable[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(list(values))
    return buf.getvalue()


HEADER_LINE = _csv_line(CSV_COLUMNS)


def _complete_prefix_length(data: bytes) -> int:
    """Length of `data` up to and including its last newline (0 if none)."""
    return data.rfind(b"\n") + 1


class CsvAppender:
    """Appends EpisodeResult rows to episodes.csv, each durable once `append` returns."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if not self.path.exists() or self.path.stat().st_size == 0:
            atomic_write_text(self.path, HEADER_LINE)
        data = self.path.read_bytes()
        if not data.startswith(HEADER_LINE.encode()):
            first = data.split(b"\n", 1)[0].decode("utf-8", "replace")
            raise ResultsFileError(
                f"{self.path} has header {first!r}, expected {HEADER_LINE.strip()!r}; "
                "use a fresh --out directory for this version of the schema"
            )
        keep = _complete_prefix_length(data)
        if keep < len(data):
            # a row cut off by a kill: drop it (its episode will be rerun)
            with open(self.path, "r+b") as fh:
                fh.truncate(keep)
                fh.flush()
                os.fsync(fh.fileno())
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)

    def append(self, result: EpisodeResult) -> None:
        row = result.row()
        line = _csv_line(format_value(row[c]) for c in CSV_COLUMNS).encode("utf-8")
        written = os.write(self._fd, line)
        if written != len(line):  # never seen for one small row on a local disk, but be sure
            raise OSError(f"short write to {self.path}: {written} of {len(line)} bytes")
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> CsvAppender:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def read_episodes(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Rows of episodes.csv as dicts with typed values; [] if the file is missing.

    An incomplete last line (a write cut off by a kill) is ignored. If an episode
    appears more than once (it should not), the last row wins.
    """
    path = Path(path)
    if not path.exists():
        return []
    data = path.read_bytes()
    data = data[: _complete_prefix_length(data)]
    reader = csv.reader(io.StringIO(data.decode("utf-8")))
    header = next(reader, None)
    if header is None:
        return []
    header = tuple(header)
    # An older schema (no label, config hash or field metrics) is read with those
    # columns at their defaults, so old sweep directories can still be reported.
    # (an older file has at least the first schema: planner, scenario, seed and the
    # metric columns that were there from the start)
    first = {"planner", "scenario", "seed"} | set(METRIC_COLUMNS) - set(ADDED_COLUMNS)
    older = header != CSV_COLUMNS and first <= set(header) <= set(CSV_COLUMNS)
    if header != CSV_COLUMNS and not older:
        raise ResultsFileError(f"{path} has columns {list(header)}, expected {list(CSV_COLUMNS)}")
    rows: dict[tuple, dict[str, Any]] = {}
    for values in reader:
        if len(values) != len(header):
            continue
        text = dict(zip(header, values, strict=True))
        if older and not text.get("label"):
            text["label"] = text["planner"]
        row = {c: parse_value(c, text.get(c, ADDED_COLUMNS.get(c, ""))) for c in CSV_COLUMNS}
        rows[(row["label"], row["scenario"], row["seed"])] = row
    return list(rows.values())


def completed_keys(path: str | os.PathLike) -> set[tuple[str, str, int]]:
    """(label, scenario, seed) of every episode already in episodes.csv."""
    return {(r["label"], r["scenario"], r["seed"]) for r in read_episodes(path)}


def safe_name(text: str) -> str:
    """A file-system-safe version of a planner or scenario label."""
    return re.sub(r"[^A-Za-z0-9._=-]+", "_", text).strip("_") or "_"


def trajectory_path(out_dir: str | os.PathLike, planner: str, scenario: str, seed: int) -> Path:
    return (
        Path(out_dir)
        / "trajectories"
        / safe_name(planner)
        / safe_name(scenario)
        / (f"seed_{int(seed):05d}.npz")
    )


def save_trajectory(path: str | os.PathLike, arrays: dict[str, Any]) -> None:
    """Write a compressed .npz atomically. Values must be arrays or strings."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    atomic_write_bytes(path, buf.getvalue())


def load_trajectory(path: str | os.PathLike) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}
