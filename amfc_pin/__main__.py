"""``python -m amfc_pin``: the ``amfc-pin`` console script."""

import sys

from amfc_pin.cli.entry import console_main

sys.exit(console_main())
