"""``python -m adrc_design.cli``."""

import sys

from adrc_design.cli import main

sys.exit(main())
