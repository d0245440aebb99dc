"""``python -m qpshare``: the command line."""

import sys

from qpshare.apps.cli import main

sys.exit(main())
