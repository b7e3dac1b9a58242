"""``python -m bench`` is the ``trajbench`` command."""

import sys

from .cli import main

sys.exit(main())
