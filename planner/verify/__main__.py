"""``python -m planner.verify`` (planner.verify.cli)."""

import sys

from planner.verify.cli import main

if __name__ == "__main__":
    sys.exit(main())
