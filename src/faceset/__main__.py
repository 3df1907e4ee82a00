"""``python -m faceset``: the ``faceset`` command."""

import sys

from .cli import main

sys.exit(main())
