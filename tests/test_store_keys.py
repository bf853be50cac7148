"""Stored episodes are keyed by behaviour versions (:mod:`uavspoof_env.behaviour`), not by the
source: an edit that changes no behaviour re-keys nothing, a bump re-keys what it covers, and the
committed stores are keyed to the current versions. Nothing is flown here."""

import ast
import functools
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from uavspoof_env.agents.residual import BASED
from uavspoof_env.behaviour import BEHAVIOUR_VERSIONS, ENV

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("uavspoof_env", "baselines", "agents")
LEARNED = [ROOT / "reference/learning/ppo/seed_0", ROOT / "reference/learning/ppo_engaged/seed_0"]  # end to end; over bilevel

# the keys of a sample of episodes as the commands compute them, in a process that imports the copy
KEYS = """
import json, sys
import uavspoof_env.agents.evaluate as ev
from uavspoof_env.harness import reproduce, store
import uavspoof_env.behaviour

copy = sys.argv[1]
files = [m.__file__ for m in (uavspoof_env.behaviour, store, reproduce, ev)]
assert all(f.startswith(copy) for f in files), files
keys = {t["key"]: store.spec_hash(reproduce.episode_spec(t)) for t in reproduce._tasks(1)}
missions = ev.suite_missions("heldout", 4)
for p in [*ev.SCRIPTED, *sys.argv[2:], "mypolicy:make"]:
    pol = ev.policy_spec(p)
    keys |= {f"evaluate/{p}/{i}": store.spec_hash(ev.episode_spec(pol, "heldout", i, m)) for i, m in enumerate(missions)}
print(json.dumps(keys))
"""


def _copy(tmp_path: Path, name: str) -> Path:
    dst = tmp_path / name
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, dst / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", dst)
    return dst


def _keys(copies: dict[str, Path], tmp_path: Path) -> dict[str, dict[str, str]]:
    """Each copy's keys, computed in parallel processes with the copy first on ``sys.path``."""
    user = tmp_path / "user"
    user.mkdir(exist_ok=True)
    (user / "mypolicy.py").write_text("def make(env):\n    raise NotImplementedError\n")
    runs = {
        name: subprocess.Popen(
            [sys.executable, "-c", KEYS, str(copy), *map(str, LEARNED)],
            cwd=user,
            env=os.environ | {"PYTHONPATH": str(copy)},
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name, copy in copies.items()
    }
    out = {}
    for name, run in runs.items():
        stdout, stderr = run.communicate(timeout=300)
        assert run.returncode == 0, f"{name}: {stderr}"
        out[name] = json.loads(stdout)
    return out


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, f"{path}: expected one {old!r}"
    path.write_text(text.replace(old, new))


def _same_code(before: str, after: str, path: Path, rename: tuple[str, str] | None = None) -> None:
    """The edit left the module's code as it was (``rename``: but for one name)."""
    dump = ast.dump(ast.parse(after))
    if rename:
        dump = dump.replace(f"id='{rename[1]}'", f"id='{rename[0]}'")
    assert dump == ast.dump(ast.parse(before)), f"{path}: the edit changed the code"


# --- the edits that change no behaviour ------------------------------------------------------------------


def docstrings(copy: Path) -> None:
    """Reword the module docstrings of the kernel, the world, a policy and the behaviour versions."""
    for rel in (
        "uavspoof_env/sim/kernel.py",
        "uavspoof_env/sim/world.py",
        "uavspoof_env/baselines/bilevel.py",
        "uavspoof_env/behaviour.py",
    ):
        path = copy / rel
        text = path.read_text()
        assert text.startswith('"""') and ast.get_docstring(ast.parse(text)), rel
        path.write_text(text.replace('"""', '"""Reworded. ', 1))
        assert (ast.get_docstring(ast.parse(path.read_text())) or "").startswith("Reworded. "), rel


def comments(copy: Path) -> None:
    """Add a comment line at the top of every module."""
    for pkg in PACKAGES:
        for path in (copy / pkg).rglob("*.py"):
            path.write_text("# an added comment\n" + path.read_text())


HEADER = re.compile(r"^(?P<indent>\s*)(?P<head>(?:async\s+)?def \w+)\((?P<args>.+)\)(?P<ret>\s*->\s*[^:]+)?:(?P<rest>\s*(#.*)?)$")


def _split_args(args: str) -> list[str]:
    """``args`` split at its top-level commas (outside brackets and strings)."""
    parts, depth, quote, start = [], 0, "", 0
    for i, c in enumerate(args):
        if quote:
            quote = "" if c == quote and args[i - 1] != "\\" else quote
        elif c in "'\"":
            quote = c
        elif c in "([{":
            depth += 1
        elif c in ")]}":
            depth -= 1
        elif c == "," and depth == 0:
            parts.append(args[start:i].strip())
            start = i + 1
    return [p for p in [*parts, args[start:].strip()] if p]


def rewrap(copy: Path) -> None:
    """Rewrap the arguments of every one-line function header, one argument a line."""
    for pkg in PACKAGES:
        for path in (copy / pkg).rglob("*.py"):
            before = path.read_text()
            defs = {n.lineno for n in ast.walk(ast.parse(before)) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)}
            lines = []
            for n, line in enumerate(before.splitlines(), 1):
                m = HEADER.match(line) if n in defs else None
                if m and "lambda" not in m["args"]:
                    inner = m["indent"] + "    "
                    args = "".join(f"{inner}{a},\n" for a in _split_args(m["args"]))
                    line = f"{m['indent']}{m['head']}(\n{args}{m['indent']}){m['ret'] or ''}:{m['rest']}"
                lines.append(line)
            after = "\n".join(lines) + "\n"
            _same_code(before, after, path)
            path.write_text(after)


def _rename_local(path: Path, func: str, old: str, new: str) -> None:
    """Rename the local variable ``old`` of the top-level function ``func`` by its positions in the tree."""
    before = path.read_text()
    tree = ast.parse(before)
    (node,) = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == func]
    names = [n for stmt in node.body for n in ast.walk(stmt) if isinstance(n, ast.Name) and n.id == old]
    assert any(isinstance(n.ctx, ast.Store) for n in names), f"{func} binds no {old}"
    lines = before.splitlines(keepends=True)
    for n in sorted(names, key=lambda n: (n.lineno, n.col_offset), reverse=True):
        text = lines[n.lineno - 1]
        assert text[n.col_offset : n.end_col_offset] == old
        lines[n.lineno - 1] = text[: n.col_offset] + new + text[n.end_col_offset :]
    after = "".join(lines)
    _same_code(before, after, path, rename=(old, new))
    path.write_text(after)


def rename(copy: Path) -> None:
    """Rename a local variable of the functions that list the episodes of each command."""
    _rename_local(copy / "uavspoof_env/harness/reproduce.py", "_tasks", "tasks", "queue")
    _rename_local(copy / "uavspoof_env/agents/evaluate.py", "suite_missions", "missions", "chosen")


def move(copy: Path) -> None:
    """Move ``policy_name`` from ``uavspoof_env/agents/evaluate.py`` to ``uavspoof_env/agents/report.py`` and import it back."""
    src, dst = copy / "uavspoof_env/agents/evaluate.py", copy / "uavspoof_env/agents/report.py"
    text = src.read_text()
    (node,) = [n for n in ast.parse(text).body if isinstance(n, ast.FunctionDef) and n.name == "policy_name"]
    lines = text.splitlines(keepends=True)
    body = "".join(lines[node.lineno - 1 : node.end_lineno])
    src.write_text(
        "".join(lines[: node.lineno - 1])
        + "from uavspoof_env.agents.report import policy_name\n"
        + "".join(lines[node.end_lineno :])
    )
    dst.write_text(dst.read_text() + "\n\n" + body)


EDITS = (docstrings, comments, rewrap, rename, move)


def _bump(copy: Path, part: str | None = None) -> None:
    """Bump ``ENV`` (``part`` None) or a policy part's version in the copy."""
    path = copy / "uavspoof_env/behaviour.py"
    if part is None:
        _edit(path, f"\nENV = {ENV}\n", f"\nENV = {ENV + 1}\n")
    else:
        _edit(path, f'"{part}": {BEHAVIOUR_VERSIONS[part]}', f'"{part}": {BEHAVIOUR_VERSIONS[part] + 1}')


def test_edits_that_change_no_behaviour_keep_every_key_and_bumps_change_theirs(tmp_path):
    copies = {"unedited": _copy(tmp_path, "unedited")}
    for edit in EDITS:
        copies[edit.__name__] = _copy(tmp_path, edit.__name__)
        edit(copies[edit.__name__])
    for part in (None, "bilevel", "learned"):
        copies[f"bump {part or 'env'}"] = _copy(tmp_path, f"bump_{part or 'env'}")
        _bump(copies[f"bump {part or 'env'}"], part)
    keys = _keys(copies, tmp_path)
    base = keys.pop("unedited")
    assert len(base) == 15 + 4 * 6 and len(set(base.values())) == len(base)
    for edit in EDITS:
        assert keys[edit.__name__] == base, edit.__name__
    # a bump of the environment re-keys every episode, a user's policy's included
    assert all(keys["bump env"][k] != h for k, h in base.items())
    # a policy's bump re-keys the episodes that fly it, and only those
    residual = f"evaluate/{LEARNED[1]}/"
    flies = {
        "bilevel": lambda k: k.startswith(("bilevel/", "evaluate/bilevel/", residual)),
        "learned": lambda k: k.startswith(tuple(f"evaluate/{p}/" for p in LEARNED)),
    }
    for part, flown in flies.items():
        changed = {k for k, h in base.items() if keys[f"bump {part}"][k] != h}
        assert changed == {k for k in base if flown(k)} and changed, part


# --- the committed stores --------------------------------------------------------------------------------


@functools.cache
def _setup(run: str) -> str:
    return json.loads((ROOT / run / "settings.json").read_text())["setup"]


def _parts(spec: dict) -> set[str]:
    """The behaviour parts a stored episode flies."""
    if "source_sha256" in spec:
        return set()
    if "model_sha256" not in spec:
        return {spec["policy"]}
    return {"learned", "bilevel"} if _setup(spec["policy"]) in BASED else {"learned"}


STORES = sorted(ROOT.glob("reference/**/episodes.jsonl"))


@pytest.mark.parametrize("path", STORES, ids=lambda p: str(p.parent.relative_to(ROOT)))
def test_the_committed_stores_are_keyed_to_the_current_versions(path):
    """After a bump these fail until the stores are flown again."""
    for n, line in enumerate(path.read_text().splitlines(), 1):
        spec = json.loads(line)["spec"]
        code = spec["code"]
        assert code["env"] == ENV, f"line {n}: env {code['env']}, now {ENV}"
        assert code["policies"] == {p: BEHAVIOUR_VERSIONS[p] for p in sorted(_parts(spec))}, f"line {n}"


def test_every_committed_store_is_checked():
    assert len(STORES) >= 9
