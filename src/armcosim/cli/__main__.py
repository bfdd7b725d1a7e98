"""``python -m armcosim.cli``: the ``armcosim`` command."""
import sys

from . import main

sys.exit(main())
