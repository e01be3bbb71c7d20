"""Execute every notebook in its quick setting (SWARMBARRIER_QUICK=1); any error fails."""

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = sorted((Path(__file__).parents[1] / "notebooks").glob("*.ipynb"))


def test_the_notebooks_exist():
    names = [p.name for p in NOTEBOOKS]
    assert names[:3] == ["01_reproduce_paper.ipynb", "02_heuristic_vs_optimal.ipynb",
                         "03_threat_uncertainty.ipynb"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs_clean(path, monkeypatch, tmp_path):
    monkeypatch.setenv("SWARMBARRIER_QUICK", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors
    # every notebook shows at least one figure, inline (an image in its outputs), and none
    # goes through a temporary folder
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if "image/png" in o.get("data", {})]
    assert images
    assert not any("tempfile" in c.source for c in nb.cells if c.cell_type == "code")
    # the notebooks define no algorithm: no function or class definitions in code cells
    for c in nb.cells:
        if c.cell_type == "code":
            assert "\ndef " not in "\n" + c.source and "\nclass " not in "\n" + c.source
