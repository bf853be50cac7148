"""Dependencies point one way, part by part.

The environment (``uavspoof_env`` without its upper parts) is layered ``core`` -> ``config`` ->
``sim`` -> ``views`` -> ``learning`` -> the command line; above it sit the upper parts
``baselines`` (scripted policies) -> ``harness`` -> ``benchmarks`` -> ``agents``. A part names no
part above it in any form: import statements, module paths handed to
``__import__``/``importlib``, or strings like ``"uavspoof_env.harness.reproduce"`` that something
could import. The environment reaches the upper parts only through :mod:`uavspoof_env.registry`.
"""

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
IMPORT_CALLS = {"__import__", "import_module", "find_spec", "reload"}
UPPER = ("baselines", "harness", "benchmarks", "agents")  # in order, lowest first
ENV_LAYERS = ("core", "config", "sim", "views", "learning", "cli")
# the table of the earlier layout's module paths names every part on purpose
COMPAT = {"uavspoof_env/_renamed.py"}


def _above(layers: tuple[str, ...], part: str) -> tuple[str, ...]:
    return layers[layers.index(part) + 1 :]


def _rules() -> list[tuple[str, tuple[str, ...]]]:
    """(folder, the parts it may not import), every folder of the package covered; the docstrings of
    an environment layer may mention a layer above it, never an upper part (strings are checked
    for those, in :func:`test_the_environment_names_no_upper_part`)."""
    rules = [(f"uavspoof_env/{p}", _above(ENV_LAYERS, p) + UPPER) for p in ENV_LAYERS]
    rules += [(f"uavspoof_env/{p}", _above(UPPER, p)) for p in UPPER]
    return rules


def _qualified(parts: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(f"uavspoof_env.{p}" for p in parts)


def _named(module: str, forbidden: tuple[str, ...]) -> bool:
    return any(module == f or module.startswith(f + ".") for f in forbidden)


def _violations(files: list[Path], forbidden: tuple[str, ...], in_strings: tuple[str, ...] | None = None) -> list[str]:
    """Where ``files`` import a module of ``forbidden``, or name one of ``in_strings`` (default: the
    same) in a string that something could import."""
    # "uavspoof_env.harness.reproduce", "uavspoof_env.agents.cli:add_train", not "uavspoof_env.harnessed"
    strings = forbidden if in_strings is None else in_strings
    pattern = re.compile(rf"(?<![\w.-])({'|'.join(re.escape(f) for f in strings)})([.:][A-Za-z_]|\b)")
    found = []
    assert files
    for path in files:
        rel = path.relative_to(ROOT).as_posix()
        if rel in COMPAT:
            continue
        tree = ast.parse(path.read_text(), rel)
        for node in ast.walk(tree):
            where = f"{rel}:{getattr(node, 'lineno', '?')}"
            if isinstance(node, ast.Import):
                found += [f"{where}: import {a.name}" for a in node.names if _named(a.name, forbidden)]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
                found += [
                    f"{where}: from {node.module} import ..." for m in names[:1] if any(_named(n, forbidden) for n in names)
                ]
            elif isinstance(node, ast.Call):
                func = node.func
                name = func.id if isinstance(func, ast.Name) else func.attr if isinstance(func, ast.Attribute) else None
                if name in IMPORT_CALLS and node.args:
                    arg = node.args[0]
                    if isinstance(arg, ast.Constant) and isinstance(arg.value, str) and _named(arg.value, forbidden):
                        found.append(f"{where}: {name}({arg.value!r})")
            elif strings and isinstance(node, ast.Constant) and isinstance(node.value, str) and pattern.search(node.value):
                found.append(f"{where}: string naming a module: {pattern.search(node.value).group(0)!r}...")
    return found


def _env_files() -> list[Path]:
    """The environment's modules: the package without its upper parts."""
    upper = tuple(ROOT / "uavspoof_env" / p for p in UPPER)
    return [p for p in sorted((ROOT / "uavspoof_env").rglob("*.py")) if not any(u in p.parents for u in upper)]


@pytest.mark.parametrize("folder,forbidden", _rules(), ids=[r[0] for r in _rules()])
def test_a_part_names_no_part_above_it(folder, forbidden):
    upper = tuple(p for p in forbidden if p in UPPER)
    assert _violations(sorted((ROOT / folder).rglob("*.py")), _qualified(forbidden), _qualified(upper)) == []


def test_the_environment_names_no_upper_part():
    assert _violations(_env_files(), _qualified(UPPER)) == []


def test_every_module_is_covered():
    covered = set(_env_files())
    for p in UPPER:
        covered |= set((ROOT / "uavspoof_env" / p).rglob("*.py"))
    assert covered == set((ROOT / "uavspoof_env").rglob("*.py"))
    assert {d.name for d in (ROOT / "uavspoof_env").iterdir() if (d / "__init__.py").exists()} == set(ENV_LAYERS + UPPER)


@pytest.mark.parametrize(
    "source",
    [
        "import uavspoof_env.baselines",
        "import uavspoof_env.agents.train as t",
        "from uavspoof_env.baselines.bilevel import BiLevel",
        "from uavspoof_env import harness",
        "__import__('uavspoof_env.harness.reproduce', fromlist=['main'])",
        "importlib.import_module('uavspoof_env.agents')",
        "x = 'uavspoof_env.agents.evaluate'",
        "x = 'uavspoof_env.baselines:make_bilevel'",
    ],
)
def test_the_check_sees_every_form(tmp_path, monkeypatch, source):
    (tmp_path / "m.py").write_text(source + "\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert _violations([tmp_path / "m.py"], _qualified(UPPER))


def test_the_check_leaves_other_names_alone(tmp_path, monkeypatch):
    (tmp_path / "m.py").write_text(
        'import stable_baselines3\nfrom uavspoof_env import sim\nx = {"agents": 1}\n'
        'y = "requires stable-baselines3.x"\nz = "the agents. Then"\nw = "uavspoof_env.harnessed"\n'
    )
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert _violations([tmp_path / "m.py"], _qualified(UPPER)) == []


def test_importing_every_environment_module_loads_no_upper_part():
    modules = sorted(".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__") for p in _env_files())
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}:\n"
        "    try:\n"
        "        importlib.import_module(m)\n"
        "    except ModuleNotFoundError as e:\n"  # the SB3 views without the train extra
        "        if e.name.split('.')[0] not in ('stable_baselines3', 'torch'):\n"
        "            raise\n"
        f"upper = {('baselines', 'agents') + _qualified(UPPER)!r}\n"
        "print(sorted(m for m in sys.modules if any(m == u or m.startswith(u + '.') for u in upper)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["[]"]
