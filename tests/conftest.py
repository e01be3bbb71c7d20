"""Test tiers: ``python -m pytest`` runs the default tier; ``python -m pytest -m slow`` the rest.

The slow tier holds what needs minutes or outside programs: the notebooks, the Dask
clusters, the headless-Chromium view and the planner at N >= 2000. Whole files are listed in
:data:`SLOW_FILES`, single tests in :data:`SLOW_TESTS` (the name before any ``[...]``), each
with why it is slow.

On several cores (pytest-xdist), the controller starts one background process that loads the
compiled executor kernel, compiling it on a machine where numba's cache is empty; the
workers' own loads wait for it (``planner.executor.compiled.compile_lock``) instead of each
compiling the same kernel while the other core could be running tests.
"""

import subprocess
import sys

import matplotlib
import pytest

matplotlib.use("Agg")

SLOW_FILES = {
    "test_notebooks.py": "executes the five notebooks",
    "test_dask.py": "starts dask.distributed clusters",
    "test_html_view.py": "renders the view in headless Chromium",
}
SLOW_TESTS = {
    "test_hex_at_ten_thousand_is_feasible_and_no_worse_than_the_plain_lattice":
        "hex layout at N = 10 000",
    "test_multiscale_sum_of_squares_on_the_scaled_engagement_at_2000": "assignment at N = 2000",
}

#: single cases of a parametrised test (the full name), where the default tier keeps the others
SLOW_CASES = {
    "test_compact_reaches_packing_record_with_default_budget[31]":
        "the largest record case (n = 15, 20 stay)",
    "test_mission_files_follow_the_firmware_and_the_profile[ardupilot]":
        "a second 50-UAV mission export (px4 stays)",
    "test_mission_files_follow_the_firmware_and_the_profile[px4_amsl]":
        "a third 50-UAV mission export (px4 stays)",
    # the larger cases of a property the default tier checks on smaller ones
    "test_compact_reaches_packing_record_with_default_budget[15]": "n = 15 (up to 13 stay)",
    "test_compact_reaches_packing_record_with_default_budget[20]": "n = 20 (up to 13 stay)",
    "test_capture_not_below_hex_or_compact[24-2.5]": "n = 24 (n = 12, 16 stay)",
    "test_capture_not_below_hex_or_compact[30-8.0]": "n = 30 (n = 12, 16 stay)",
    "test_full_runs_agree[law0-sc0-200]": "N = 200 (N = 30, 40 stay)",
    "test_full_runs_agree[law2-sc2-200]": "N = 200 (N = 30, 40 stay)",
    "test_planned_flight_agrees[200-1]": "N = 200 (N = 5 stays)",
    "test_hybrid_every_step_agrees[sc0-200-1-120]": "N = 200 (N = 12, 30 stay)",
    "test_other_layouts_and_seeds_get_home[0.4-Method.COMPACT-1-20]":
        "a 20-UAV compact mission (the grid one stays)",
    "test_timed_references_keep_every_pair_apart_within_the_profile"
    "[ardupilot-ardupilot-copter]": "a second firmware's export (px4 stays)",
    "test_four_of_twenty_lost_reform_a_sixteen_disk_barrier[50.0]":
        "a second loss time (22 s stays)",
}
SLOW_TESTS.update({
    "test_ctrl_c_in_table1_leaves_a_clean_resumable_store":
        "a whole Table 1 run interrupted and resumed (the runner's own tests stay)",
    "test_resume_after_interruption": "an experiment interrupted and resumed in a subprocess",
    "test_default_search_above_the_switch_is_feasible_and_deterministic":
        "two default searches above the near-pair switch",
    "test_json_report_up_to_n_25": "a benchmark run, the plain-Python loop reference included",
})


def pytest_collection_modifyitems(config, items):
    for item in items:
        name = item.originalname if hasattr(item, "originalname") else item.name
        if item.path.name in SLOW_FILES or name in SLOW_TESTS or item.name in SLOW_CASES:
            item.add_marker(pytest.mark.slow)


_WARM_UP = "from planner.executor.compiled import warm_up; warm_up()"
_background = []


def pytest_configure(config):
    distributed = getattr(config.option, "dist", "no") != "no"
    if distributed and not hasattr(config, "workerinput"):  # the xdist controller
        _background.append(subprocess.Popen([sys.executable, "-c", _WARM_UP],
                                            stdout=subprocess.DEVNULL,
                                            stderr=subprocess.DEVNULL))


def pytest_unconfigure(config):
    for proc in _background:
        if proc.poll() is None:
            proc.terminate()
        proc.wait()
