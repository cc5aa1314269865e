"""``python -m harness`` is ``csgcheck``."""

import sys

from .cli import main

sys.exit(main())
