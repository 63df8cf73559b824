"""``python -m perlin_warp`` is the ``perlin-warp`` command."""

import sys

from .cli import console_main

sys.exit(console_main())
