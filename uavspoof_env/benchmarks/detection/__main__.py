"""``python -m uavspoof_env.benchmarks.detection``: the ``uavspoof detection`` command."""

import sys

from uavspoof_env.benchmarks.detection import _parser, main

sys.exit(main(_parser().parse_args()))
