"""``python -m uavspoof_env``: the ``uavspoof`` command line, for an environment without the script."""

import sys

from uavspoof_env.cli import main

sys.exit(main())
