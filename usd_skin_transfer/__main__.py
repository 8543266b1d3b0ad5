"""``python -m usd_skin_transfer``: same as the ``usdskintransfer`` command."""

import sys

from .cli import main

sys.exit(main())
