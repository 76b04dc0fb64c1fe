"""``python -m uavhitch`` runs the command line."""

import sys

from uavhitch.cli import main

sys.exit(main())
