"""``python -m luxel.cli``: the same as the ``luxel`` console script."""

import sys

from . import main

sys.exit(main())
