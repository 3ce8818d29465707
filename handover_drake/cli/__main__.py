"""python -m handover_drake.cli: the same as the handover command."""

import sys

from handover_drake.cli import main

sys.exit(main())
