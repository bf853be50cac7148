"""examples/gymnasium_vector.py runs as the README shows it (a fresh process, a few hundred steps)."""

import re
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "examples" / "gymnasium_vector.py"


def test_gymnasium_vector_example_runs():
    out = subprocess.run([sys.executable, str(SCRIPT), "--steps", "120"], capture_output=True, text=True, check=True).stdout
    for mode, cls in (("vector_entry_point", "CentralizedVectorEnv"), ("sync", "SyncVectorEnv"), ("async", "AsyncVectorEnv")):
        assert re.search(rf"{mode}: {cls}: 4 envs, mean reward -?\d", out), out
    # 64 worlds, 50-step episodes, next-step autoreset: episodes end at steps 50 and 101
    assert "wrapper stack: 128 episodes, lengths [50]" in out, out
