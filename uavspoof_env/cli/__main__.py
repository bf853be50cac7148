"""``python -m uavspoof_env.cli``: the ``uavspoof`` command line (as ``python -m uavspoof_env``)."""

import sys

from uavspoof_env.cli.main import main

if __name__ == "__main__":  # importing the module (a walk over the package's modules) runs nothing
    sys.exit(main())
