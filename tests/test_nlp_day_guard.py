"""The NLP searches have a day guard that ``--force`` does not lift: past the size caps,
``--force`` ran a compact or capture search of any size that fitted in memory, although one
search at n = 1000 already took minutes. Each CLI now refuses, before any work, a search (or
a set of searches) estimated at more than a day, and names the largest size that fits.

The memory guard (n x n assignment problems) allows n up to about 19 000 on 24 GB, so the
tests give the guard unlimited memory: the day must bind on its own."""

import importlib
import re

import pytest

from planner import resources
from planner.resources import (DAY_S, MAX_NLP_N, check_layout_size, check_nlp_total,
                               nlp_day_n, nlp_seconds)


@pytest.fixture
def unlimited_memory(monkeypatch):
    monkeypatch.setattr(resources, "available_bytes", lambda: float("inf"))


def _most(message: str, option: str) -> int:
    m = re.search(rf"at most {re.escape(option)} (\d+)", message)
    assert m, message
    return int(m.group(1))


@pytest.mark.parametrize("method", ["compact", "capture"])
def test_the_estimate_grows_with_n_and_is_the_fewest_iterations_at_the_cap(method):
    cap = MAX_NLP_N[method]
    assert nlp_seconds(cap, method) == pytest.approx(
        resources.NLP_ITERATIONS_MIN * resources.NLP_SECONDS_PER_ITERATION[method])
    times = [nlp_seconds(n, method) for n in (cap, 2 * cap, 4 * cap)]
    assert times[0] < times[1] < times[2]
    # a power law: doubling n multiplies the time by the same factor, 2 ** growth
    assert times[1] / times[0] == pytest.approx(2.0 ** resources.NLP_GROWTH)
    assert times[2] / times[1] == pytest.approx(2.0 ** resources.NLP_GROWTH)


@pytest.mark.parametrize("method", ["compact", "capture"])
def test_the_largest_size_fits_in_a_day_and_one_more_does_not(method, unlimited_memory):
    k = nlp_day_n(method)
    assert k > MAX_NLP_N[method]
    assert nlp_seconds(k, method) <= DAY_S < nlp_seconds(k + 1, method)
    check_layout_size(k, [method], force=True)  # allowed with --force
    with pytest.raises(ValueError) as info:
        check_layout_size(k + 1, [method, "hex"], force=True)
    text = str(info.value)
    assert "over a day" in text and text.startswith(f"--n {k + 1}:")
    assert _most(text, "--n") == k


def test_without_force_the_cap_still_speaks_first(unlimited_memory):
    with pytest.raises(ValueError, match="the NLP layouts are capped"):
        check_layout_size(MAX_NLP_N["compact"] + 1, ["compact"])


def test_lattice_methods_have_no_day_guard(unlimited_memory):
    check_layout_size(nlp_day_n("compact") * 2, ["hex", "grid"], force=True)


def test_searches_that_fit_one_by_one_are_refused_together(unlimited_memory):
    k = nlp_day_n("compact")
    each = [k // 2, k // 2 + 1, k // 2 + 2]  # each within a day, together over it
    assert all(nlp_seconds(n, "compact") <= DAY_S for n in each)
    assert sum(nlp_seconds(n, "compact") for n in each) > DAY_S
    with pytest.raises(ValueError, match="over a day"):
        check_nlp_total({"compact": each}, what="--compact-n")
    check_nlp_total({"compact": each[:1], "hex": each}, what="--compact-n")  # hex is free


@pytest.mark.parametrize("module,argv,option", [
    ("analysis.nlp_scale", ["--compact-n", "{over}", "--capture-n", "", "--force",
                            "--no-progress"], "--compact-n"),
    ("planner.solve", ["--n", "{over}", "--method", "compact", "--force"], "--n"),
])
def test_the_clis_refuse_a_search_over_a_day_before_any_work(module, argv, option, capsys,
                                                             tmp_path, unlimited_memory):
    k = nlp_day_n("compact")
    argv = [a.replace("{over}", str(k + 1)) for a in argv]
    if module == "analysis.nlp_scale":
        argv += ["--out", str(tmp_path / "o")]
    assert importlib.import_module(module).main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "over a day" in err[0], err
    assert _most(err[0], option) == k
    assert not (tmp_path / "o").exists()


def test_nlp_scale_refuses_sizes_that_are_over_a_day_together(capsys, tmp_path,
                                                              unlimited_memory):
    k = nlp_day_n("compact")
    sizes = ",".join(str(k // 2 + i) for i in range(3))
    main = importlib.import_module("analysis.nlp_scale").main
    assert main(["--compact-n", sizes, "--capture-n", "", "--force", "--no-progress",
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "in all, over a day" in err[0], err
