"""The verification page's numbers come from the stored run: docs/verification.md carries
measured numbers only inside its generated blocks, every table there is stamped, and a
synthetic stored run is drawn into the blocks (its values, a refused profile said so)."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

from analysis.report import generate
from analysis.report.markdown import blocks_of, tables_without_stamp
from analysis.report.stamp import STAMP_PREFIX, current_stamp, write_stamp

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "verification.md"


def _row(wind: str, h: float, sep: float) -> dict:
    phases = [{"phase": p, "total_max_m": h + k / 100} for k, p in enumerate(("takeoff",
                                                                             "transit"))]
    return {"vehicle": "px4-multicopter", "wind": wind, "wind_label": wind,
            "airframe": "px4-sih-quadx", "airframe_why": "`px4-sih-quadx` covers it.",
            "reference": "flown", "n": 4, "duration_s": 9.0, "d_safe_m": 2.0, "margin_m": 0.0,
            "horizontal_max_m": h, "horizontal_p99_m": h / 2, "vertical_max_m": 0.0123,
            "vertical_p99_m": 0.0111, "total_max_m": h + 0.001, "min_separation_m": sep,
            "pairs_below_d_safe": 0, "reference_min_separation_m": 2.5, "barrier_s": 30.25,
            "t_arrive_s": 50.39, "barrier_before_threat": True,
            "tight": [{"pair": [1, 3], "min_m": sep, "at_s": 12.34, "phase": "transit",
                       "slack_m": sep - 2, "reference_m": 2.5}],
            "per_phase": phases, "separation_per_phase": [], "flight_cpu_s": 77.0,
            "flight_wall_s": 80.0, "feedforward_window": 3}


def _stored(folder: Path) -> None:
    folder.mkdir(parents=True)
    doc = {"n": 4, "method": "hex", "launch": "grid", "vehicles": ["px4-multicopter",
                                                                   "ardupilot-copter"],
           "winds": ["none", "constant:4.5,0,0"], "duration_s": None, "sim_dt_s": 0.01,
           "figure": {"vehicle": "px4-multicopter", "wind": "constant:4.5,0,0"},
           "rows": [_row("none", 0.1876, 2.4321), _row("constant:4.5,0,0", 0.3512, 2.2109),
                    {"vehicle": "ardupilot-copter", "wind": "none",
                     "refused": "no RotorPy airframe covers it"}]}
    (folder / "verify_study.json").write_text(json.dumps(doc))
    for name in ("separation.png", "tracking.png"):
        (folder / name).write_bytes(b"")
    write_stamp(folder, current_stamp("python -m analysis.report.verify_study --out X"))


def test_verification_page_numbers_only_in_generated_blocks():
    text = PAGE.read_text(encoding="utf-8")
    assert {"verify-setting", "verify-airframe", "verify-table", "verify-phases",
            "verify-figure"} <= set(blocks_of(text))
    outside = re.sub(r"<!-- generated:([\w-]+) -->.*?<!-- /generated:\1 -->", "", text,
                     flags=re.S)
    outside = re.sub(r"```.*?```", "", outside, flags=re.S)  # the example commands
    outside = re.sub(r"§\d+\.\d+", "", outside)  # section numbers
    assert re.findall(r"\b\d+\.\d+\s*(?:m|s|m/s)?\b", outside) == []
    assert tables_without_stamp(text, STAMP_PREFIX) == []


def test_synthetic_run_is_drawn_into_the_blocks(tmp_path):
    runs, out = tmp_path / "docs" / "results" / "runs", tmp_path / "docs" / "results"
    _stored(runs / "verify")
    shutil.copy(PAGE, tmp_path / "docs" / "verification.md")
    pages = generate.doc_pages(runs, out)
    page = pages[tmp_path / "docs" / "verification.md"]
    blocks = blocks_of(page)
    table = blocks["verify-table"]
    for value in ("0.188", "0.351", "2.432", "2.211", "UAVs 1-3, transit, t = 12.3 s",
                  "constant 4.5, 0, 0 m/s", "refused: no RotorPy airframe covers it"):
        assert value in table, value
    assert "0.198" in blocks["verify-phases"]  # transit of the first row: 0.1876 + 0.01
    assert "results/runs/verify/separation.png" in blocks["verify-figure"]
    assert tables_without_stamp(page, STAMP_PREFIX) == []
    results = generate.render(runs, out)[out / "verify.md"]
    assert "0.351" in results and tables_without_stamp(results, STAMP_PREFIX) == []
    # drawn once more from the same run: the same text, byte for byte
    (tmp_path / "docs" / "verification.md").write_text(page)
    assert generate.doc_pages(runs, out)[tmp_path / "docs" / "verification.md"] == page
