"""``python -m toolbox``: see :mod:`toolbox.cli`."""

import sys

from .cli import main

sys.exit(main())
