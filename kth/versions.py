"""The versions that produced an output, recorded in every summary and export (one place for the record)."""

from __future__ import annotations

import mujoco

import kth


def versions() -> dict[str, str]:
    """``{"kth": ..., "mujoco": ...}``: the model's and the physics engine's versions for an output's provenance."""
    return {"kth": kth.__version__, "mujoco": mujoco.__version__}
