"""Test tiers: ``python -m pytest`` runs the default tier; ``python -m pytest -m slow`` the rest.

The slow tier holds what needs minutes or outside programs: the notebooks, the Dask
clusters, the headless-Chromium view and the planner at N >= 2000. Whole files are listed in
:data:`SLOW_FILES`, single tests in :data:`SLOW_TESTS` (the name before any ``[...]``), each
with why it is slow.
"""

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


def pytest_collection_modifyitems(config, items):
    for item in items:
        name = item.originalname if hasattr(item, "originalname") else item.name
        if item.path.name in SLOW_FILES or name in SLOW_TESTS:
            item.add_marker(pytest.mark.slow)
