"""Execute every notebook in notebooks/ top to bottom with its shipped defaults.

A notebook that raises fails the test. The kernel is the running interpreter's own ipykernel
(never a kernelspec found elsewhere on the machine), started in a temporary directory so that a
notebook writing files leaves the repository untouched. Committed notebooks must carry no outputs.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
# A hang guard per cell, not a speed test: speed is measured in benchmarks (a wall-clock
# bound here failed a correct notebook on a loaded machine, 250 s against 180).
CELL_TIMEOUT_S = 900
NEEDS_RL = {"03_rl_baseline.ipynb"}


def _params() -> list:
    return [
        pytest.param(p, id=p.stem, marks=[pytest.mark.rl] if p.name in NEEDS_RL else [])
        for p in NOTEBOOKS
    ]


def test_notebooks_exist() -> None:
    assert NOTEBOOKS, f"no notebooks in {NOTEBOOK_DIR}"


@pytest.mark.parametrize("path", _params())
def test_committed_without_outputs(path: Path) -> None:
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    with_outputs = [i for i, c in enumerate(nb.cells) if c.cell_type == "code" and c.outputs]
    assert not with_outputs, f"{path.name}: strip the outputs of cells {with_outputs}"
    assert nb.metadata.get("kernelspec", {}).get("name") == "python3"
    assert path.stat().st_size < 200_000, f"{path.name} is {path.stat().st_size} bytes"


@pytest.mark.parametrize("path", _params())
def test_notebook_runs(path: Path, tmp_path: Path) -> None:
    from jupyter_client import KernelManager
    from jupyter_client.kernelspec import KernelSpecManager

    nb = nbformat.read(path, as_version=4)
    # kernel_dirs=[] leaves only the native "python3" spec, which launches sys.executable.
    km = KernelManager(kernel_name="python3", kernel_spec_manager=KernelSpecManager(kernel_dirs=[]))
    client = nbclient.NotebookClient(
        nb,
        km=km,
        timeout=CELL_TIMEOUT_S,
        resources={"metadata": {"path": str(tmp_path)}},
    )
    t0 = time.perf_counter()
    client.execute()  # raises CellExecutionError on the first failing cell
    print(f"{path.name}: {time.perf_counter() - t0:.0f} s")
