"""``python -m ppl_publicself.cli``: the ``publicself`` command line."""

import sys

from . import main

sys.exit(main())
