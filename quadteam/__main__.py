import sys

from quadteam.cli import main

sys.exit(main())
