"""The notebooks run top to bottom on the CPU (a failing cell fails the test), are stored
without outputs, and draw their figures.

``SWARM_NOTEBOOK_FIGURES=DIR`` also writes every rendered figure to ``DIR/<notebook>_<n>.png``
(to look at them).
"""

import base64
import json
import os
import sys
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"

#: Figures each notebook must render (one per plotting cell).
EXPECTED_FIGURES = {"sensitivity_maps.ipynb": 10, "paper_reproduction.ipynb": 6}


@pytest.fixture(scope="module")
def kernel_env(tmp_path_factory):
    """A kernel spec that runs this interpreter (the venv's), whatever ``python`` is on PATH."""
    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "kernels" / "swarm_jax_test"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "swarm_jax test", "language": "python"}))
    old = os.environ.get("JUPYTER_PATH")
    os.environ["JUPYTER_PATH"] = os.pathsep.join([str(root), *([old] if old else [])])
    yield "swarm_jax_test"
    if old is None:
        os.environ.pop("JUPYTER_PATH")
    else:
        os.environ["JUPYTER_PATH"] = old


@pytest.mark.parametrize("name", sorted(EXPECTED_FIGURES))
def test_notebook_is_stored_without_outputs(name):
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, name
    assert all(not c.outputs and c.execution_count is None for c in code), \
        f"{name} has outputs: strip them before committing"


@pytest.mark.parametrize("name", sorted(EXPECTED_FIGURES))
def test_notebook_runs_end_to_end(name, kernel_env, tmp_path, monkeypatch):
    # defaults only: the sensitivity notebook runs the ci_smoke study itself
    monkeypatch.delenv("SWARM_RESULTS", raising=False)
    # its autodiff sensitivity map over 20 s instead of 100 s (a scan of the same body, 5x
    # shorter: the notebook's slowest cell)
    monkeypatch.setenv("SWARM_SENSITIVITY_STEPS", "400")
    # that map and the control-law comparison on the paper's U-trap alone (10 obstacle slots
    # instead of the random U-traps' 16): the two cells take about 45 s instead of 70 s (mostly
    # compiling) and still draw their figures
    monkeypatch.setenv("SWARM_RANDOM_TRAPS", "0")
    scratch = tmp_path / "tmp"  # the kernel's temporary directory: nothing may be left in it
    scratch.mkdir()
    monkeypatch.setenv("TMPDIR", str(scratch))
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    client = NotebookClient(nb, kernel_name=kernel_env, timeout=600,
                            resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError on the first failing cell
    pngs = [out["data"]["image/png"] for c in nb.cells if c.cell_type == "code"
            for out in c.outputs if "image/png" in out.get("data", {})]
    errors = [out for c in nb.cells if c.cell_type == "code" for out in c.outputs
              if out.output_type == "error"]
    assert not errors
    assert len(pngs) == EXPECTED_FIGURES[name]
    assert all(len(base64.b64decode(p)) > 20_000 for p in pngs)  # a drawn figure, not a blank
    # (ipykernel keeps its own ipykernel_<pid> directory of cell sources there: not ours)
    left = [p.name for p in scratch.iterdir() if not p.name.startswith("ipykernel_")]
    assert not left, f"{name} left temporary files behind: {left}"
    save = os.environ.get("SWARM_NOTEBOOK_FIGURES")
    if save:
        Path(save).mkdir(parents=True, exist_ok=True)
        for i, p in enumerate(pngs):
            (Path(save) / f"{Path(name).stem}_{i}.png").write_bytes(base64.b64decode(p))
