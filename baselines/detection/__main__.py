"""``python -m baselines.detection``: the ``uavspoof detection`` command."""

import sys

from baselines.detection import _parser, main

sys.exit(main(_parser().parse_args()))
