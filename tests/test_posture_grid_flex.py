"""Issue 28: the README's size/posture grid (examples/sweeps/postures.toml) with the default flex shells, on the whole
model (flex shells have no half model). 96 cases, ~270 s on one core (2.8 s a case): slow."""

from __future__ import annotations

import itertools
import tomllib
from pathlib import Path

import numpy as np
import pytest

from kth.body.model import ModelOptions
from kth.body.occupant import occupant
from kth.errors import SimulationError
from kth.scenarios.sled import SledConfig, build, run

GRID_FILE = Path(__file__).resolve().parents[1] / "examples" / "sweeps" / "postures.toml"
_SWEEP = tomllib.loads(GRID_FILE.read_text())
CASES = list(itertools.product(_SWEEP["grid"]["occupant"], _SWEEP["grid"]["hip_flexion"],
                               _SWEEP["grid"]["hip_adduction"], _SWEEP["activation"]["sets"]))
#: Cases that still diverge in the crash at the 0.1 ms step (they run at 5e-5 s): the small female's thinnest shells
#: (sartorius, gracilis: stable step 0.141-0.143 ms at rest) flatten, the membrane tube's square section being a
#: mechanism, and the flattened ring's top mode rises ~1.4x (sartorius 12.9k -> 17.9-18.9k rad/s, omega dt 1.79-1.89
#: against Euler's ~1.8 with the shells' damping).
FLATTENED = {("f05", 60.0, -10.0, "passive"), ("f05", 60.0, -5.0, "passive"), ("f05", 75.0, 5.0, "passive")}


def _param(case: tuple) -> object:
    marks = [pytest.mark.xfail(raises=SimulationError, strict=True, reason="flattened shell tube")] \
        if case in FLATTENED else []
    return pytest.param(*case, marks=marks, id="-".join(str(x) for x in case))


@pytest.mark.slow
@pytest.mark.parametrize("size, hip, adduction, activation", [_param(c) for c in CASES])
def test_grid_case_runs_seated_with_flex_shells(size, hip, adduction, activation):
    r = run(build(SledConfig(model=ModelOptions(shells="flex", occupant=occupant(size)), activation=activation,
                             hip_flexion_deg=hip, hip_adduction_deg=adduction)))
    f = r.channels["femur_l_mid_axial_N"]
    assert np.all(np.isfinite(f)) and 1000.0 < float(f.max()) < 30000.0  # seated (kth.scenarios.seated) and loaded
