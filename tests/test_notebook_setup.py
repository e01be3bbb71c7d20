"""The notebooks' setting cell: the hint to set SWARMBARRIER_QUICK is printed only when the
quick setting is not already on (the cell is run as plain Python, without a kernel)."""

import contextlib
import io
import json
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).parents[1] / "notebooks").glob("*.ipynb"))
HINT = "set SWARMBARRIER_QUICK=1"


def _setting_cell(path: Path) -> str:
    cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
    (src,) = ["".join(c["source"]) for c in cells
              if c["cell_type"] == "code" and "QUICK =" in "".join(c["source"])]
    return "\n".join(line for line in src.splitlines() if not line.startswith("%"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
@pytest.mark.parametrize("value,quick", [("1", True), (None, False), ("0", False)])
def test_quick_hint_only_when_quick_is_off(path, value, quick, monkeypatch):
    if value is None:
        monkeypatch.delenv("SWARMBARRIER_QUICK", raising=False)
    else:
        monkeypatch.setenv("SWARMBARRIER_QUICK", value)
    with contextlib.redirect_stdout(io.StringIO()) as out:
        exec(_setting_cell(path), {})
    text = out.getvalue().strip()
    assert text.startswith("quick setting" if quick else "full setting")
    assert (HINT in text) is not quick


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_saved_setting_output_matches_the_cell(path):
    """A stored output of the setting cell says the hint only with the full setting."""
    cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
    for c in cells:
        if c["cell_type"] == "code" and "QUICK =" in "".join(c["source"]):
            for o in c.get("outputs", []):
                text = "".join(o.get("text", []))
                assert (HINT in text) == text.startswith("full setting"), text
