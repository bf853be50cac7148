"""Dependencies point one way: ``agents`` -> ``baselines`` -> ``uavspoof_env``.

The environment package names neither upper package in any form (import statements, module paths
handed to ``__import__``/``importlib``, or strings like ``"baselines.reproduce"`` that something
could import); they reach it through :mod:`uavspoof_env.registry`. ``baselines`` does not import
``agents`` either.
"""

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
IMPORT_CALLS = {"__import__", "import_module", "find_spec", "reload"}


def _module_path_pattern(names):
    # "baselines.reproduce", "agents.cli:add_train", but not "stable_baselines3" or "stable-baselines3"
    return re.compile(rf"(?<![\w.-])({'|'.join(names)})[.:][A-Za-z_]")


def _violations(package: str, forbidden: tuple[str, ...]) -> list[str]:
    top = lambda module: (module or "").split(".")[0]  # noqa: E731
    pattern = _module_path_pattern(forbidden)
    found = []
    files = sorted((ROOT / package).rglob("*.py"))
    assert files, package
    for path in files:
        rel = path.relative_to(ROOT).as_posix()
        tree = ast.parse(path.read_text(), rel)
        for node in ast.walk(tree):
            where = f"{rel}:{getattr(node, 'lineno', '?')}"
            if isinstance(node, ast.Import):
                found += [f"{where}: import {a.name}" for a in node.names if top(a.name) in forbidden]
            elif isinstance(node, ast.ImportFrom):
                if node.level == 0 and top(node.module) in forbidden:
                    found.append(f"{where}: from {node.module} import ...")
            elif isinstance(node, ast.Call):
                func = node.func
                name = func.id if isinstance(func, ast.Name) else func.attr if isinstance(func, ast.Attribute) else None
                if name in IMPORT_CALLS and node.args:
                    arg = node.args[0]
                    if isinstance(arg, ast.Constant) and isinstance(arg.value, str) and top(arg.value) in forbidden:
                        found.append(f"{where}: {name}({arg.value!r})")
            elif isinstance(node, ast.Constant) and isinstance(node.value, str) and pattern.search(node.value):
                found.append(f"{where}: string naming a module: {pattern.search(node.value).group(0)!r}...")
    return found


def test_the_environment_package_names_neither_baselines_nor_agents():
    assert _violations("uavspoof_env", ("baselines", "agents")) == []


def test_baselines_does_not_import_agents():
    assert _violations("baselines", ("agents",)) == []


@pytest.mark.parametrize(
    "source",
    [
        "import baselines",
        "import agents.train as t",
        "from baselines.bilevel import BiLevel",
        "__import__('baselines.reproduce', fromlist=['main'])",
        "importlib.import_module('agents')",
        "x = 'agents.evaluate'",
        "x = 'baselines:make_bilevel'",
    ],
)
def test_the_check_sees_every_form(tmp_path, monkeypatch, source):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "m.py").write_text(source + "\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert _violations("pkg", ("baselines", "agents"))


def test_the_check_leaves_other_names_alone(tmp_path, monkeypatch):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "m.py").write_text(
        'import stable_baselines3\nx = {"agents": 1}\ny = "requires stable-baselines3.x"\nz = "the agents. Then"\n'
    )
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert _violations("pkg", ("baselines", "agents")) == []


def test_importing_every_environment_module_loads_no_upper_package():
    modules = sorted(
        ".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        for p in (ROOT / "uavspoof_env").rglob("*.py")
    )
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}:\n"
        "    try:\n"
        "        importlib.import_module(m)\n"
        "    except ModuleNotFoundError as e:\n"  # vector without the train extra
        "        if e.name.split('.')[0] not in ('stable_baselines3', 'torch'):\n"
        "            raise\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('baselines', 'agents')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["[]"]
