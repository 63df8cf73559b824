"""``python -m perlin_warp`` is the ``perlin-warp`` command."""

import sys

from .cli import main

sys.exit(main())
