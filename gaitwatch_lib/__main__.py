"""``python -m gaitwatch_lib``: the same as the ``gaitwatch`` command."""

import sys

from gaitwatch_lib.cli import main

sys.exit(main())
