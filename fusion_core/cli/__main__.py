"""``python -m fusion_core.cli``: the same as the ``fusion-review`` console script."""

import sys

from fusion_core.cli import main

sys.exit(main())
