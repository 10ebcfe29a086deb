"""``python -m iamarl``: the ``iamarl`` command (:mod:`iamarl.cli`)."""

import sys

from iamarl.cli import main

sys.exit(main())
