"""The resumable episode store behind ``uavspoof reproduce`` and ``uavspoof evaluate``.

``DIR/episodes.jsonl`` holds one JSON record a line. Each record carries ``spec``, everything that
determines the episode (command, policy and its options or its model file's hash, scenario and
settings, seed, :func:`code_version`), and ``spec_hash``, the hash of that spec, so a rerun reuses
exactly the episodes whose spec is unchanged and flies the others again.

The code enters a spec by behaviour versions, not by its source: the environment's and those of
the policies the episode flies (:mod:`uavspoof_env.behaviour`, bumped by any change that changes
a flown episode), and the numerical libraries' versions. An edit that changes no episode (a
docstring, a comment, a refactor) reruns nothing; the replay check, which re-flies a sample of the
committed records bit for bit, catches a change that should have bumped a version.

- :func:`spec_hash` keys a spec; :func:`code_version` is the code part of every spec;
- :func:`load` reads the valid records by ``spec_hash`` (a torn last line, from a kill in the middle
  of a write, is cut off and said so; any other damage raises :class:`StoreError` naming the file
  and the line; records from before the keying are counted and never reused);
- :class:`EpisodeLog` appends records, one ``write`` of a whole line each, so a kill leaves at most
  a torn last line;
- :func:`reuse` splits a run's specs into stored records and episodes still to fly, and says so.

Any runner (the process pool here, a cluster backend later) can stream into the same file.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Iterable
from importlib import metadata
from pathlib import Path

LIBRARIES = ("numpy", "scipy", "numba", "casadi")  # their versions can change the floating point too
# what every episode record of uavspoof_env.harness.rollout holds, and what each command adds: a reused record
# lacking one would fail in the command's summary, far from the line
EPISODE_FIELDS = (
    "seed",
    "steps",
    "terminated",
    "arrival_step",
    "arrival_spread_s",
    "mission_time_s",
    "cost_zone_steps",
    "cost_estimation_steps",
    "control_effort",
    "wall_s",
    "attacked",
)
RECORD_FIELDS: dict[str, tuple[str, ...]] = {
    "reproduce": (*EPISODE_FIELDS, "key", "policy", "scenario", "r_effect", "policy_stats"),
    "evaluate": (*EPISODE_FIELDS, "policy", "suite", "index", "scenario", "num_agents"),
}


class StoreError(ValueError):
    """A damaged episode store (a ValueError, so the command line prints it as one line)."""


def version(dist: str) -> str | None:
    """An installed distribution's version (None if it is not installed)."""
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def code_version(policies: Iterable[str]) -> dict:
    """The code part of a spec: the environment's behaviour version, those of the named policy
    parts the episode flies (:func:`uavspoof_env.behaviour.policy_versions`; none for a user's
    policy, which its spec keys by its source file) and the numerical libraries' versions."""
    from uavspoof_env.behaviour import ENV, policy_versions

    return {"env": ENV, "policies": policy_versions(policies)} | {lib: version(lib) for lib in LIBRARIES}


def file_hash(path: str | Path) -> str:
    """SHA-256 of a file, or of a folder's files by relative path (an RLlib checkpoint): a learned
    policy's model is keyed by its content, not its path."""
    p = Path(path)
    if not p.is_dir():
        return hashlib.sha256(p.read_bytes()).hexdigest()
    h = hashlib.sha256()
    for f in sorted(q for q in p.rglob("*") if q.is_file()):
        h.update(f.relative_to(p).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def spec_hash(spec: dict) -> str:
    """The key of a spec: SHA-256 (16 hex digits) of its canonical JSON."""
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]


def load(path: str | Path, say: Callable[[str], None] = print) -> dict[str, dict]:
    """Valid records of the store at ``path`` by ``spec_hash`` (empty if there is none).

    A last line without its newline is a write cut short: it is cut from the file (so the next
    append starts a clean line) and its episode runs again. A line that does not parse anywhere
    else raises :class:`StoreError`, as does a record whose ``spec_hash`` is not its spec's or that
    lacks a field its command's records hold (:data:`RECORD_FIELDS`). Records without
    ``spec_hash`` (written before the keying) are counted and ignored."""
    path = Path(path)
    if not path.exists():
        return {}
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1  # everything after the last newline is a torn write
    if end < len(data):
        with path.open("r+b") as fh:
            fh.truncate(end)
        torn = data.count(b"\n") + 1
        say(f"{path}: dropped a half-written last line (line {torn}, {len(data) - end} bytes); its episode runs again")
    records, old = {}, 0
    for n, line in enumerate(data[:end].splitlines(), 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except ValueError as err:
            raise StoreError(f"{path}, line {n}: not a JSON record ({err}); move the file away or delete that line") from None
        if not isinstance(rec, dict):
            raise StoreError(f"{path}, line {n}: expected a JSON object, got {type(rec).__name__}")
        if "spec_hash" not in rec:
            old += 1
            continue
        _check_record(rec, f"{path}, line {n}")
        records[rec["spec_hash"]] = rec
    if old:
        say(
            f"{path}: {old} record(s) of an older format (written before episodes were keyed by what "
            "determines them) are not reused; their episodes run again"
        )
    return records


def _check_record(rec: dict, where: str) -> None:
    """A keyed record is reused only whole: its ``spec`` hashes to its ``spec_hash``, and it holds
    the fields its command's records have (:data:`RECORD_FIELDS`)."""
    spec = rec.get("spec")
    if not isinstance(spec, dict):
        raise StoreError(f"{where}: a record with a spec_hash but {'no' if spec is None else 'a non-object'} spec")
    if spec_hash(spec) != rec["spec_hash"]:
        raise StoreError(f"{where}: spec_hash {rec['spec_hash']!r} is not the hash of the record's spec ({spec_hash(spec)!r})")
    missing = [f for f in RECORD_FIELDS.get(str(spec.get("command")), ()) if f not in rec]
    if missing:
        raise StoreError(
            f"{where}: a {spec['command']} record without {', '.join(missing)}; move the file away or delete that line"
        )


def reuse(path: str | Path, specs: Iterable[dict], say: Callable[[str], None] = print) -> tuple[dict[str, dict], list[dict]]:
    """``(stored, todo)``: the stored records whose spec is among ``specs`` by ``spec_hash``, and
    the specs still to fly. Says how many of each, and how many stored records match none."""
    stored = load(path, say)
    specs = list(specs)
    wanted = {spec_hash(s) for s in specs}
    found = {h: r for h, r in stored.items() if h in wanted}
    todo = [s for s in specs if spec_hash(s) not in found]
    other = len(stored) - len(found)
    note = f" ({other} stored record(s) for other settings or code left as they are)" if other else ""
    say(f"{Path(path)}: reusing {len(found)} stored episode(s), running {len(todo)}{note}")
    return found, todo


class EpisodeLog:
    """Append-only writer: ``with EpisodeLog(path) as log: log.append(spec, record)``."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def __enter__(self) -> EpisodeLog:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        return self

    def append(self, spec: dict, record: dict) -> dict:
        """Write ``record`` with its ``spec`` and ``spec_hash`` as one line, in one ``write`` call
        (a kill leaves the line whole or torn at the end, never mixed with the next); return it."""
        rec = {**record, "spec": spec, "spec_hash": spec_hash(spec)}
        line = (json.dumps(rec) + "\n").encode()
        if os.write(self._fd, line) != len(line):  # a regular file takes it whole unless the disk is full
            raise OSError(f"{self.path}: short write (disk full?)")
        return rec

    def __exit__(self, *exc) -> None:
        os.close(self._fd)
