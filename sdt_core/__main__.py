"""``python -m sdt_core`` is the ``sdt`` command."""

import sys

from .cli import main

sys.exit(main())
