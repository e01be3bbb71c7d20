"""The generated results pages and README's numbers (analysis.report)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from analysis.report import generate
from analysis.report.markdown import blocks_of, fill_blocks, stamp_tables, tables_without_stamp
from analysis.report.stamp import STAMP_PREFIX, read_stamp
from analysis.report.studies import STUDIES

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"


def test_stamps_go_before_every_table_and_a_missing_one_is_found():
    text = "# t\n\nwords\n| a | b |\n|---|---|\n| 1 | 2 |\n\nmore\n\n| c |\n|---|\n"
    assert tables_without_stamp(text, STAMP_PREFIX) == [4, 10]
    stamped = stamp_tables(text, STAMP_PREFIX + " x.</sub>")
    assert tables_without_stamp(stamped, STAMP_PREFIX) == []
    assert stamped.count(STAMP_PREFIX) == 2  # one per table, not one per row


def test_marked_blocks_are_replaced_and_an_unknown_block_is_an_error():
    doc = "a\n<!-- generated:x -->\nold\n<!-- /generated:x -->\nb\n"
    assert blocks_of(fill_blocks(doc, {"x": "new 1\nnew 2"})) == {"x": "new 1\nnew 2\n"}
    with pytest.raises(KeyError):
        fill_blocks(doc, {})


def test_every_stored_run_is_stamped_and_every_page_table_carries_the_stamp():
    for spec in STUDIES:
        stamp = read_stamp(RESULTS / "runs" / spec.name)
        assert stamp.command.startswith(f"python -m {spec.module} "), stamp
        assert len(stamp.digest) == 16 and stamp.cpus >= 1 and stamp.date[:4].isdigit()
        assert not stamp.quick, f"{spec.name}: the stored run is a smoke test"
    for page in RESULTS.glob("*.md"):
        assert tables_without_stamp(page.read_text(encoding="utf-8"), STAMP_PREFIX) == [], page


def test_pages_and_readme_are_what_the_stored_runs_give():
    stale = generate.stale_files(RESULTS / "runs", RESULTS, ROOT / "README.md")
    assert stale == [], f"run `python -m analysis.report` to redraw: {stale}"


def test_readme_carries_numbers_only_in_generated_blocks():
    import re

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert set(blocks_of(text)) == {"setup", "main-job", "highlights"}
    outside = re.sub(r"<!-- generated:([\w-]+) -->.*?<!-- /generated:\1 -->", "", text,
                     flags=re.S)
    # a measured figure: a decimal number, or a number followed by a unit of time or speed
    measured = re.findall(r"\b\d+\.\d+\s*(?:s|ms|×|x|%|m/s)\b|\b\d+\s*(?:s|ms|min)\b(?!\w)",
                          outside)
    assert measured == [], measured


def test_quick_setting_is_refused_over_the_stored_runs():
    done = subprocess.run([sys.executable, "-m", "analysis.report", "--run", "faults",
                           "--quick"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert done.stderr.startswith("error: --quick")


@pytest.mark.slow
def test_quick_run_of_every_study_gives_stamped_pages(tmp_path):
    readme = tmp_path / "README.md"
    shutil.copy(ROOT / "README.md", readme)
    done = subprocess.run([sys.executable, "-m", "analysis.report", "--run", "all", "--quick",
                           "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "pages"),
                           "--readme", str(readme)], cwd=ROOT, capture_output=True, text=True,
                          timeout=1800)
    assert done.returncode == 0, done.stderr
    pages = sorted((tmp_path / "pages").glob("*.md"))
    assert {p.stem for p in pages} == {s.name for s in STUDIES} | {"setup", "index"}
    for page in pages:
        text = page.read_text(encoding="utf-8")
        assert tables_without_stamp(text, STAMP_PREFIX) == [], page
        if page.stem != "index":  # a quick run says it is a smoke test
            assert "A smoke test" in text, page
    assert generate.stale_files(tmp_path / "runs", tmp_path / "pages", readme) == []
    assert blocks_of(readme.read_text()) == {k: v.rstrip("\n") + "\n" for k, v in
                                             generate.readme_blocks(tmp_path / "runs").items()}
