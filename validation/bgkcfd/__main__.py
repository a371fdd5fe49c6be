"""``python -m bgkcfd``: the ``bgkcfd`` command (``python -m bgkcfd --help``)."""

import sys

from .cli import main

sys.exit(main())
