"""``python -m app.cli``: the ``poolbot`` command, for a checkout that is not installed."""

import sys

from app.cli import main

sys.exit(main())
