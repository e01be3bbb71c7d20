"""What a refusal says: write failures name the file being written (not the temporary file
beside it, nor none), ``--json ''`` is refused by every CLI that has ``--json``, and a
repeated swarm size (or sigma) is refused by ``compare`` as by ``table1``."""

from __future__ import annotations

import errno
import importlib
import os
from pathlib import Path

import pytest

import planner.io


def _one_error(err: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("error:")]
    assert len(errors) == 1 and "Traceback" not in err, err
    return errors[0]


@pytest.mark.parametrize("code,filename", [(errno.EFBIG, None), (errno.ENOSPC, "tmp"),
                                           (errno.EACCES, "tmp")])
def test_a_write_failure_names_the_target_not_the_temporary_file(code, filename, tmp_path):
    target = tmp_path / "out.json"

    def failing(tmp):
        Path(tmp).write_text("half")
        raise OSError(code, os.strerror(code), *([tmp] if filename else []))

    with pytest.raises(OSError) as info:
        planner.io.atomic_write(target, failing)
    assert info.value.filename == str(target) and info.value.errno == code
    assert list(tmp_path.iterdir()) == []  # the temporary file is gone, no target written


def test_solve_reports_a_failed_write_naming_the_target(monkeypatch, tmp_path, capsys):
    from planner import solve

    def too_large(self, *args, **kwargs):  # the disk refuses the bytes: no file named
        raise OSError(errno.EFBIG, os.strerror(errno.EFBIG))

    target = tmp_path / "a.json"
    monkeypatch.setattr(Path, "write_text", too_large)
    assert solve.main(["--n", "3", "--method", "hex", "--json", str(target)]) == 1
    line = _one_error(capsys.readouterr().err)
    assert f"cannot write {str(target)!r}: File too large" in line, line
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("module,argv", [
    ("planner.solve", []), ("planner.simulate", []), ("analysis.records_check", []),
    ("analysis.bench", []), ("analysis.safety_study", []),
])
def test_an_empty_json_path_is_refused(module, argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert importlib.import_module(module).main(argv + ["--json", ""]) == 2
    assert "--json" in _one_error(capsys.readouterr().err)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("module,option", [
    ("analysis.compare", "--sizes"), ("analysis.compare", "--capture-sizes"),
    ("analysis.table1", "--sizes"), ("analysis.safety_study", "--sizes"),
])
@pytest.mark.parametrize("value", ["5,5", "5,10,5", "5:10,5"])
def test_a_repeated_size_is_refused_by_every_cli(module, option, value, capsys):
    rc = importlib.import_module(module).main([option, value])
    assert rc == 2
    assert option in _one_error(capsys.readouterr().err)


def test_compare_refuses_a_repeated_sigma(capsys):
    from analysis import compare

    assert compare.main(["--sigmas", "5,5.0"]) == 2
    assert "--sigmas" in _one_error(capsys.readouterr().err)


@pytest.mark.parametrize("module,argv,option", [
    ("planner.solve", ["--n", "3", "--method", "hex", "--json", "/proc/x.json"], "--json"),
    ("planner.solve", ["--n", "3", "--method", "hex", "--json", "/sys/x.json"], "--json"),
    ("analysis.compare", ["--sizes", "3", "--out", "/proc/cmp"], "--out"),
    ("analysis.table1", ["--sizes", "3", "--trials", "1", "--out", "/proc/t1"], "--out"),
])
def test_a_folder_that_refuses_new_files_is_refused_before_work(module, argv, option, capsys):
    """/proc and /sys pass os.access for root; the probe file shows they take no file."""
    assert importlib.import_module(module).main(argv) == 2
    line = _one_error(capsys.readouterr().err)
    assert option in line and "is not writable" in line, line


def test_the_writability_probe_leaves_nothing_behind(tmp_path):
    from planner.cli import output_path

    assert output_path("--json", str(tmp_path / "a.json")) == tmp_path / "a.json"
    assert output_path("--out", str(tmp_path / "dir"), directory=True) == tmp_path / "dir"
    assert list(tmp_path.iterdir()) == []
