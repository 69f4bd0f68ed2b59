"""``python -m spin_ocp``: the ``spin-ocp`` command line."""

import sys

from .cli import main

sys.exit(main())
