"""The documentation site builds with no broken link or missing page, and its CLI reference
is each command's own --help."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from analysis.report.cli_reference import COMMANDS, help_text

ROOT = Path(__file__).resolve().parents[1]


def test_mkdocs_build_strict(tmp_path):
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}  # the theme's banner is not a page
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
                           str(tmp_path / "site")], cwd=ROOT, capture_output=True, text=True,
                          timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-4000:]
    cli = (tmp_path / "site" / "cli" / "index.html").read_text(encoding="utf-8")
    for module in COMMANDS:  # every command's reference made it into the page
        assert f"python -m {module}" in cli


def test_cli_reference_is_the_parsers_own_help():
    for module in COMMANDS:
        text = help_text(module)
        assert text.startswith("usage:") and "--help" in text, module
        assert "(default: None)" not in text, module
