"""``python -m rcdpr``: the ``rcdpr`` command line (:mod:`rcdpr.cli`)."""

import sys

from rcdpr.cli import main

sys.exit(main())
