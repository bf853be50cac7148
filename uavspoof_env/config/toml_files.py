"""Scenario files: :func:`load_toml` reads a ``.toml`` mission, a base (a preset or another file)
and settings on top of it."""

from __future__ import annotations

import tomllib
from pathlib import Path

from uavspoof_env.config.presets import from_preset
from uavspoof_env.config.settings import ScenarioConfig
from uavspoof_env.config.validation import show_value


def load_toml(path: str | Path, _chain: tuple[Path, ...] = ()) -> ScenarioConfig:
    """A scenario file (UTF-8, a byte-order mark allowed): ``base`` then any settings, a
    ``[reward]`` table too. ``base`` is a preset name (default ``"paper"``) or another ``.toml``
    file, a relative path read from this file's directory (not the working directory). A bad
    setting's error starts with the file that holds it; a chain of bases that comes back to a file
    raises ``ValueError`` showing the chain."""
    path = Path(path)
    here = path.resolve()
    if here in _chain:
        raise ValueError(f"base: the chain of base files loops: {' -> '.join(map(str, (*_chain, here)))}")
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8-sig"))
    except UnicodeDecodeError as err:
        raise ValueError(f"{path}: not UTF-8 text: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path}: invalid TOML: {err}") from None
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise ValueError(f"{path}: invalid TOML: arrays or tables nested too deeply to read") from None
    base = data.pop("base", "paper")
    if not isinstance(base, str):
        raise TypeError(f"{path}: base: expected a preset name or a .toml path, got {show_value(base)}")
    if base.endswith(".toml"):
        base_file = path.parent / base
        if not base_file.is_file():
            raise ValueError(
                f"{path}: base: no file {str(base_file.resolve())!r} (a relative base is read from the file's directory)"
            )
        base = load_toml(base_file, (*_chain, here))  # its errors name that file
    try:
        return from_preset(base, **data)
    except (ValueError, TypeError) as err:
        raise (TypeError if isinstance(err, TypeError) else ValueError)(f"{path}: {err}") from err
