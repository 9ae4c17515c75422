"""``python -m host`` = the ``softloop`` command."""

import sys

from host.cli import main

sys.exit(main())
