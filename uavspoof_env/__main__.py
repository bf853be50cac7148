"""``python -m uavspoof_env``: the ``uavspoof`` command line, for an environment without the script."""

import sys

from uavspoof_env.cli import main

if __name__ == "__main__":  # importing the module (a walk over the package's modules) runs nothing
    sys.exit(main())
