"""The notebooks in notebooks/ run end to end (in their small test mode) and stay stored clean.

Each notebook is executed by nbclient in a fresh kernel, in a temporary folder, with
``MDMP_NOTEBOOK_TEST=1`` in the environment (the kernel inherits it), which makes the notebook
pick a small scene and shrink its loops.

The kernel is this interpreter (``sys.executable``): the test writes a kernelspec named
``mdmp-notebook-test`` into a temporary folder and puts that folder first on ``JUPYTER_PATH``, so
neither a ``python3`` kernelspec of the user's (in ~/.local/share/jupyter) nor one of another
environment is picked up, and nothing is installed outside the temporary folder. This works from
a fresh virtual environment with the ``test`` extras installed.

``PYTHONWARNINGS`` is removed from the kernel's environment: Drake emits a few warnings that a
"-W error" setting would turn into failures of the notebook rather than of the library.
"""

import json
import re
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
KERNEL_NAME = "mdmp-notebook-test"

#: Notebook -> patterns (multiline regular expressions) that its printed output must contain.
EXPECTED = {
    "quickstart": [r"^status: feasible$", r"^verifier: feasible "],
    "paper_examples": [r"^solved [1-9]\d* example\(s\)$"],
    "custom_robot": [r"^planning with the unicycle: reached ", r"^verifier: feasible$"],
    "mathematical_program": [r"^sum_y: default program \d+\.\d+, customised \d+\.\d+$",
                             r"^customised  feasible .*verifier: feasible$"],
}


@pytest.fixture(scope="session")
def kernel_dir(tmp_path_factory) -> Path:
    """A Jupyter data folder holding one kernelspec that runs this interpreter."""
    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "kernels" / KERNEL_NAME
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "mdmp_drake notebook test",
        "language": "python",
    }), encoding="utf-8")
    return root


def _stream_text(nb) -> str:
    return "".join(out.get("text", "") for cell in nb.cells if cell.cell_type == "code"
                   for out in cell.get("outputs", []) if out.get("output_type") == "stream")


@pytest.mark.notebook
@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_notebook_runs(name, tmp_path, kernel_dir, monkeypatch):
    monkeypatch.setenv("MDMP_NOTEBOOK_TEST", "1")
    monkeypatch.setenv("JUPYTER_PATH", str(kernel_dir))
    monkeypatch.delenv("PYTHONWARNINGS", raising=False)
    monkeypatch.chdir(tmp_path)
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name=KERNEL_NAME,
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError, with the traceback, when a cell fails
    text = _stream_text(nb)
    for pattern in EXPECTED[name]:
        assert re.search(pattern, text, re.MULTILINE), (
            f"{name}.ipynb printed nothing matching {pattern!r}; its output:\n{text}")
    figures = sum(1 for cell in nb.cells if cell.cell_type == "code"
                  for out in cell.outputs if "image/png" in out.get("data", {}))
    assert figures > 0, f"{name}.ipynb displayed no figure"


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_notebook_stored_clean(name):
    """Stored with outputs cleared, the python3 kernelspec, and the test-mode switch first."""
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    nbformat.validate(nb)
    assert nb.metadata.kernelspec.name == "python3"
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    for cell in code:
        assert cell.outputs == [] and cell.execution_count is None, (
            f"{name}.ipynb is stored with outputs; clear them before committing")
    assert 'test_mode = os.environ.get("MDMP_NOTEBOOK_TEST") == "1"' in code[0].source


def test_every_notebook_is_tested():
    assert sorted(p.stem for p in NOTEBOOKS.glob("*.ipynb")) == sorted(EXPECTED)
