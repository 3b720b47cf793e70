"""``python -m lce_jump_env.cli``: the ``lce-jump`` command."""

import sys

from . import main

sys.exit(main())
