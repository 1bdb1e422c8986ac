"""`python -m warp_sph` is the `warp-sph` command."""

import sys

from .cli import main

sys.exit(main())
