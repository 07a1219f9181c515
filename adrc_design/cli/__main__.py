"""``python -m adrc_design.cli``."""

__all__: list[str] = []

import sys

from adrc_design.cli import main

sys.exit(main())
