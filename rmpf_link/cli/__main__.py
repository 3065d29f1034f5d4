"""``python -m rmpf_link.cli``: the same as the ``rmpf-link`` command."""

import sys

from rmpf_link.cli import main

sys.exit(main())
