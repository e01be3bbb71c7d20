"""``python -m analysis.sensitivity``: the study's command line (:mod:`.cli`)."""

import sys

from analysis.sensitivity.cli import main

sys.exit(main())
