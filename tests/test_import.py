import subprocess
import sys


def test_import_loads_neither_casadi_nor_torch():
    code = "import sys, uavspoof_env; print('casadi' in sys.modules, 'torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]
