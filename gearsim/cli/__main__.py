"""``python -m gearsim.cli``."""

import sys

from gearsim.cli import main

sys.exit(main())
