"""``python -m fdsc``: the command line."""

import sys

from fdsc.cli import main

sys.exit(main())
