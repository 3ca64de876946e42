"""The walkthrough notebook runs top to bottom and prints the exact mode-2 fall.

The notebook is executed in a fresh ``python3`` kernel with ``FLEXARM_NOTEBOOK_QUICK=1`` (a
120 s virtual experiment, a coarse angle grid), in a temporary working directory.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import nbformat
import numpy as np
import pytest
from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel
from nbclient import NotebookClient

from flexarm.modes import eigenfrequencies
from flexarm.parameters import load_parameters

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "walkthrough.ipynb"
KERNEL = "python3"
FALL = re.compile(r"mode-2 fall from 0 to 90 deg \(exact, clamped shoulder\): "
                  r"(?P<percent>[-+0-9.eE]+) %")


def _outputs(nb: nbformat.NotebookNode, output_type: str) -> list[dict]:
    return [out for cell in nb.cells if cell.cell_type == "code" for out in cell.outputs
            if out.output_type == output_type]


@pytest.fixture(scope="module")
def executed(tmp_path_factory: pytest.TempPathFactory) -> nbformat.NotebookNode:
    try:
        KernelSpecManager().get_kernel_spec(KERNEL)
    except NoSuchKernel:
        pytest.fail(f"Jupyter kernel {KERNEL!r} not found: install the test extras "
                    "(pip install -e '.[test]', which brings ipykernel) and run "
                    "'python -m ipykernel install --sys-prefix'")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    workdir = tmp_path_factory.mktemp("notebook")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("FLEXARM_NOTEBOOK_QUICK", "1")
        # Each cell gets 120 s; a cell error raises CellExecutionError and fails the test.
        NotebookClient(nb, timeout=120, kernel_name=KERNEL,
                       resources={"metadata": {"path": str(workdir)}}).execute()
    return nb


def test_stored_notebook_is_clean():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    assert all(not cell.outputs and cell.execution_count is None for cell in code)
    assert "DURATION_S = 600" in code[0].source and "QUICK = False" in code[0].source


def test_notebook_runs_without_errors(executed):
    assert not _outputs(executed, "error")
    text = "".join(out["text"] for out in _outputs(executed, "stream")
                   if out["name"] == "stdout")
    assert "QUICK = True, DURATION_S = 120 s" in text


def test_notebook_draws_its_figures(executed):
    images = [out for kind in ("display_data", "execute_result")
              for out in _outputs(executed, kind) if "image/png" in out["data"]]
    # eigenfrequency sweep, mode shapes, Bode magnitude, identified FRF with coherence
    assert len(images) == 4


def test_last_cell_prints_the_exact_mode2_fall(executed):
    last = [cell for cell in executed.cells if cell.cell_type == "code"][-1]
    text = "".join(out["text"] for out in last.outputs if out.output_type == "stream")
    match = FALL.search(text)
    assert match, f"no mode-2 fall in the last cell's output: {text!r}"
    f2 = eigenfrequencies(load_parameters(), np.radians([0.0, 90.0]), 3).frequency_hz[:, 1]
    expected = 100.0 * (f2[0] - f2[1]) / f2[0]
    # printed with 12 decimals; the root bracket is 1e-12 relative, so 1e-9 % is ample
    assert math.isclose(float(match["percent"]), expected, rel_tol=0.0, abs_tol=1e-9)
    assert abs(expected - 31.7) < 0.5  # the paper's figure, within its rounding

