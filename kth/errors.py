"""The one exception base class of kth and its subclasses."""

from __future__ import annotations

import re
from collections.abc import Mapping


class KthError(Exception):
    """Base class for every error kth raises on purpose."""


class ConfigError(KthError, ValueError):
    """Bad user input (unknown name, value out of range, malformed file); names the offending field."""


class SimulationError(KthError, RuntimeError):
    """A run diverged (NaN, MuJoCo warning) and produced no result.

    Attributes:
        state: The simulation state at the start of the step that diverged (``time_s``, ``qpos``, ``qvel``, ``act``,
            ``warnings``), where the run knows it; empty otherwise.
    """

    def __init__(self, message: str, state: dict | None = None) -> None:
        super().__init__(message)
        self.state: dict = dict(state or {})


def renamed(e: ConfigError, names: Mapping[str, str]) -> ConfigError:
    """``e`` with the field names its message starts with replaced by ``names``' (a config field by the command-line
    option or the sweep file's key its value came from): ``gap must be ...`` -> ``--gap must be ...``,
    ``knee_deg / hip_flexion_deg: ...`` -> ``--knee-deg / --hip-flexion-deg: ...``; ``e`` itself when it starts
    with none of them."""
    msg = str(e)
    m = re.match(r"[A-Za-z_]\w*(?: / [A-Za-z_]\w*)*(?=[ :]|$)", msg)
    if m is None or not any(f in names for f in m.group(0).split(" / ")):
        return e
    return ConfigError(" / ".join(names.get(f, f) for f in m.group(0).split(" / ")) + msg[m.end():])
