"""``python -m lisfem.cli``."""

import sys

from lisfem.cli import main

sys.exit(main())
