"""``python -m quadteam``: the same as the ``quadteam`` command."""

import sys

from quadteam.cli import main

sys.exit(main())
