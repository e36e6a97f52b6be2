"""Validation of the KTH muscle geometry: lengths, moment arms and continuity versus an OpenSim reference."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from kth.body import anatomy
from kth.body import musculature as mu
from kth.body.anatomy import SIDES
from kth.body.skeleton import SEATED, build_skeleton, hip_quat, model_knee_qpos, segment_masses
from kth.errors import ConfigError
from kth.results.tables import write_rows

#: Coordinates swept and their ranges (deg): the validation brief's hip flexion -30..120 and adduction -30..30 deg;
#: hip rotation over the model's anatomical range (skeleton.toml [hip] rotation_range_deg, WIL); the knee over
#: Rajagopal's walker-knee range 0..120 deg (its coupling splines end there).
COORDINATES: dict[str, tuple[float, float]] = {
    "hip_flexion": (-30.0, 120.0),
    "hip_adduction": (-30.0, 30.0),
    "hip_rotation": (-60.0, 40.0),
    "knee_angle": (0.0, 120.0),
}
STEP_DEG = 0.5  # sampling step of every sweep (deg)
FD_STEP = 1e-4  # central-difference half step for moment arms (rad)
MAX_JUMP = 1e-3  # continuity criterion: largest length change between neighbouring samples (m)
#: Posture keywords (rad) of the two postures the sign checks use.
NEUTRAL = {"hip_flexion": 0.0, "hip_adduction": 0.0, "hip_rotation": 0.0, "knee_angle": 0.0}
SEATED_POSTURE = {"hip_flexion": SEATED["hip_flexion"], "hip_adduction": SEATED["hip_adduction"],
                  "hip_rotation": SEATED["hip_rotation"], "knee_angle": SEATED["knee"]}


def crosses(path: str, coordinate: str) -> bool:
    """Whether a Rajagopal path (``vaslat``) spans the joint of ``coordinate``.

    The hip coordinates act on paths with a point on the pelvis; the knee on paths with a point on the tibia or
    patella (the patella moves with the knee).
    """
    if coordinate not in COORDINATES:
        raise ConfigError(f"unknown coordinate {coordinate!r}; valid: {', '.join(COORDINATES)}")
    bodies = {p.body for p in mu.muscle_paths()[path].points}
    if coordinate == "knee_angle":
        return bool(bodies & {"tibia_r", "patella_r"})
    return "pelvis" in bodies


def angle_grid(coordinate: str, step_deg: float = STEP_DEG) -> np.ndarray:
    """Sample angles (deg) of a coordinate's sweep, both ends included."""
    lo, hi = COORDINATES[coordinate]
    n = int(round((hi - lo) / step_deg)) + 1
    return np.linspace(lo, hi, n)


@dataclass
class GeometryModel:
    """A compiled skeleton with muscle paths, posable by OpenSim coordinates."""

    model: mujoco.MjModel
    data: mujoco.MjData
    layout: mu.MuscleLayout
    parameter_set: str

    def tendon_ids(self, elements: list[str]) -> np.ndarray:
        """MuJoCo tendon ids of the named elements."""
        return np.array([self.model.tendon(e).id for e in elements], dtype=int)


def build_geometry_model(parameter_set: str = "rajagopal2016") -> GeometryModel:
    """Skeleton with a welded pelvis plus :func:`kth.body.musculature.add_muscle_paths` for both sides."""
    spec = build_skeleton(free_pelvis=False, geometry=mu.geometry_of(parameter_set))
    layout = mu.add_muscle_paths(spec, parameter_set)
    model = spec.compile()
    return GeometryModel(model, mujoco.MjData(model), layout, parameter_set)


def pose(gm: GeometryModel, posture: dict[str, float], sides: tuple[str, ...] = SIDES) -> None:
    """Write a posture (rad, :data:`NEUTRAL` keys) into qpos of both legs and compute the tendon lengths.

    No range check (the sweeps go past set_posture's limits, e.g. hip extension to 30 deg); the tibia and patella
    follow the knee angle on the model's coupling polynomials (kth.body.skeleton.model_knee_qpos), as set_posture
    places them.
    """
    m, d = gm.model, gm.data
    for s in sides:
        q = hip_quat(posture["hip_flexion"], posture["hip_adduction"], posture["hip_rotation"], s)
        adr = m.jnt_qposadr[m.joint(f"hip_{s}").id]
        d.qpos[adr:adr + 4] = q
        for name, value in model_knee_qpos(m, posture["knee_angle"], s).items():
            d.qpos[m.jnt_qposadr[m.joint(name).id]] = value
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    mujoco.mj_tendon(m, d)


@dataclass
class CoordinateSweep:
    """Lengths and moment arms of muscle elements over one coordinate (the others at ``base``).

    Attributes:
        coordinate: swept coordinate (a :data:`COORDINATES` key).
        angles_deg: sample angles, shape (n,).
        elements: element names (``vaslat_r``), shape (m,).
        paths: Rajagopal path of each element.
        length: tendon (musculotendon path) length [m], shape (n, m).
        moment_arm: -dL/dq [m] by central differences (+/- :data:`FD_STEP`), shape (n, m); positive = the muscle
            drives the coordinate positive (flexion, adduction, internal rotation, knee flexion).
    """

    coordinate: str
    angles_deg: np.ndarray
    elements: list[str]
    paths: list[str]
    length: np.ndarray
    moment_arm: np.ndarray

    def max_jump(self) -> np.ndarray:
        """Largest length change between neighbouring samples per element [m]."""
        return np.abs(np.diff(self.length, axis=0)).max(axis=0)


def sweep(gm: GeometryModel, coordinate: str, *, base: dict[str, float] | None = None,
          step_deg: float = STEP_DEG) -> CoordinateSweep:
    """Sweep ``coordinate`` over its :data:`COORDINATES` range for every element that crosses its joint.

    Args:
        gm: the geometry model.
        coordinate: ``hip_flexion``, ``hip_adduction``, ``hip_rotation`` or ``knee_angle``.
        base: the other coordinates (rad); :data:`NEUTRAL` by default.
        step_deg: sampling step (deg).

    Returns:
        The sweep (both sides' elements).
    """
    angles = angle_grid(coordinate, step_deg)
    elements = [e for e in gm.layout.elements if crosses(e.path, coordinate)]
    names = [e.name for e in elements]
    ids = gm.tendon_ids(names)
    posture = dict(NEUTRAL if base is None else base)
    length = np.empty((len(angles), len(ids)))
    arm = np.empty_like(length)
    for i, a in enumerate(np.radians(angles)):
        vals = []
        for q in (a + FD_STEP, a - FD_STEP, a):
            posture[coordinate] = q
            pose(gm, posture)
            vals.append(gm.data.ten_length[ids].copy())
        arm[i] = -(vals[0] - vals[1]) / (2.0 * FD_STEP)
        length[i] = vals[2]
    return CoordinateSweep(coordinate, angles, names, [e.path for e in elements], length, arm)


def moment_arms_at(gm: GeometryModel, posture: dict[str, float]) -> dict[tuple[str, str], float]:
    """Moment arm [m] of every element about every coordinate it crosses, at one posture (rad).

    Returns:
        ``{(element, coordinate): -dL/dq}``.
    """
    out = {}
    for c in COORDINATES:
        elements = [e for e in gm.layout.elements if crosses(e.path, c)]
        ids = gm.tendon_ids([e.name for e in elements])
        p = dict(posture)
        vals = []
        for q in (posture[c] + FD_STEP, posture[c] - FD_STEP):
            p[c] = q
            pose(gm, p)
            vals.append(gm.data.ten_length[ids].copy())
        for e, v in zip(elements, -(vals[0] - vals[1]) / (2.0 * FD_STEP)):
            out[(e.name, c)] = float(v)
    return out


# ---------------------------------------------------------------- reference

#: OpenSim 4.6 running its own published models, unchanged (scripts/opensim_published_reference.py): musculotendon
#: lengths and moment arms of every thigh muscle over four sweeps (docs/results.md, 'Muscle geometry').
PUBLISHED_CSV = "opensim_moment_arms.csv"
#: Moment-arm columns of the reference, per kth coordinate.
ARM_COLUMNS = {"hip_flexion": "ma_hip_flexion_m", "hip_adduction": "ma_hip_adduction_m",
               "hip_rotation": "ma_hip_rotation_m", "knee_angle": "ma_knee_angle_m"}
#: kth's geometry tolerances against OpenSim: moment arms within 10 % or 2 mm, whichever is larger; lengths within 5 mm.
ARM_REL_TOL = 0.10
ARM_ABS_TOL = 2e-3
LENGTH_TOL = 5e-3
#: The seated range (deg) where the tolerances must hold everywhere: hip 60-110, knee 60-120.
SEATED_RANGE = {"hip_flexion": (60.0, 110.0), "knee_angle": (60.0, 120.0)}
#: The reference model each kth parameter set's geometry is compared with, and the model of any muscle that model
#: lacks (Rajagopal has no pectineus: kth takes it from gait2392, kth/data/paths_gait2392.csv).
REFERENCE_MODELS = {"rajagopal2016": ("rajagopal2016", "gait2392"), "thesis": ("rajagopal2016", "gait2392"),
                    "rajagopal_lai2023": ("rajagopal_lai2023", "gait2392")}


@dataclass(frozen=True)
class PublishedPoint:
    """One posture of the published reference for one muscle (right side; lengths m, moment arms m)."""

    model: str
    muscle: str  # Rajagopal path name without the side, e.g. ``vaslat``
    sweep: str
    hip_flexion_deg: float
    knee_angle_deg: float
    length: float
    arms: dict[str, float]  # per :data:`ARM_COLUMNS` key


def load_published(path: str | Path | None = None) -> list[PublishedPoint]:
    """Read the published-model reference (``kth/data/opensim_moment_arms.csv`` unless ``path`` is given).

    Raises:
        ConfigError: for a missing file or a file without the reference's columns.
    """
    if path is None:
        text = resources.files("kth.data").joinpath(PUBLISHED_CSV).read_text(encoding="utf-8")
    else:
        p = Path(path)
        if not p.is_file():
            raise ConfigError(f"reference: no such file {p}")
        text = p.read_text(encoding="utf-8")
    rows = list(csv.DictReader(ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")))
    need = {"model", "muscle", "sweep", "hip_flexion_deg", "knee_angle_deg", "length_m", *ARM_COLUMNS.values()}
    if not rows or not need <= set(rows[0]):
        raise ConfigError(f"reference: expected columns {', '.join(sorted(need))}")
    return [PublishedPoint(r["model"], r["muscle"].removesuffix("_r"), r["sweep"], float(r["hip_flexion_deg"]),
                           float(r["knee_angle_deg"]), float(r["length_m"]),
                           {c: float(r[col]) for c, col in ARM_COLUMNS.items()}) for r in rows]


def reference_for(points: list[PublishedPoint], models: tuple[str, ...]) -> dict[str, list[PublishedPoint]]:
    """Each muscle's points from the first of ``models`` that has it."""
    out: dict[str, list[PublishedPoint]] = {}
    for model in models:
        for pt in points:
            if pt.model == model and (pt.muscle not in out or out[pt.muscle][0].model == model):
                out.setdefault(pt.muscle, []).append(pt)
    return out


def in_seated_range(pt: PublishedPoint) -> bool:
    """Whether a reference posture lies in :data:`SEATED_RANGE`."""
    (h0, h1), (k0, k1) = SEATED_RANGE["hip_flexion"], SEATED_RANGE["knee_angle"]
    return h0 - 1e-9 <= pt.hip_flexion_deg <= h1 + 1e-9 and k0 - 1e-9 <= pt.knee_angle_deg <= k1 + 1e-9


def arm_tolerance(ref: float) -> float:
    """The moment-arm tolerance at a reference value [m]: the larger of 10 % and 2 mm."""
    return max(ARM_REL_TOL * abs(ref), ARM_ABS_TOL)


@dataclass(frozen=True)
class PublishedAgreement:
    """kth against the published reference for one muscle, sweep and quantity.

    ``quantity`` is ``length`` or a coordinate (its moment arm). ``worst`` is the largest error divided by its
    tolerance (<= 1 passes), at ``worst_at`` = (hip flexion, knee) deg, where kth gave ``kth`` and the reference
    ``ref`` [m]; ``max_error`` the largest |kth - ref| [m].
    """

    muscle: str
    sweep: str
    quantity: str
    n: int
    max_error: float
    worst: float
    worst_at: tuple[float, float]
    kth: float
    ref: float

    @property
    def passed(self) -> bool:
        return self.worst <= 1.0


def kth_at_published(gm: GeometryModel, points: list[PublishedPoint], side: str = "r"
                     ) -> dict[tuple[str, float, float], tuple[float, dict[str, float]]]:
    """kth's length and moment arms at every posture of ``points``: ``{(muscle, hip, knee): (L, {coord: arm})}``.

    Every other coordinate at 0, as the reference; moment arms about coordinates a muscle does not cross are 0.
    """
    elements = {e.path: e.name for e in gm.layout.elements if e.name.endswith(f"_{side}")}
    postures = sorted({(p.hip_flexion_deg, p.knee_angle_deg) for p in points})
    out = {}
    for hip, knee in postures:
        posture = {**NEUTRAL, "hip_flexion": math.radians(hip), "knee_angle": math.radians(knee)}
        arms = moment_arms_at(gm, posture)
        pose(gm, posture)
        for path, name in elements.items():
            length = float(gm.data.ten_length[gm.model.tendon(name).id])
            out[(path, hip, knee)] = (length, {c: arms.get((name, c), 0.0) for c in ARM_COLUMNS})
    return out


def compare_published(gm: GeometryModel, points: list[PublishedPoint], seated_only: bool = False,
                      kth: dict[tuple[str, float, float], tuple[float, dict[str, float]]] | None = None
                      ) -> list[PublishedAgreement]:
    """Agreement of kth's right-side muscles with the published reference, per muscle, sweep and quantity.

    Args:
        gm: the geometry model.
        points: the reference (:func:`load_published`), its models per :data:`REFERENCE_MODELS`.
        seated_only: compare only the postures in :data:`SEATED_RANGE` (sweep names gain ``@seated``).
        kth: :func:`kth_at_published` of these points if already computed (it is the costly part).
    """
    ref = reference_for(points, REFERENCE_MODELS[gm.parameter_set])
    paths = {e.path for e in gm.layout.elements}
    ref = {m: [p for p in pts if in_seated_range(p) or not seated_only] for m, pts in ref.items() if m in paths}
    if kth is None:
        kth = kth_at_published(gm, [p for pts in ref.values() for p in pts])
    out = []
    for muscle, pts in sorted(ref.items()):
        for sweep_name in sorted({p.sweep for p in pts}):
            sel = [p for p in pts if p.sweep == sweep_name]
            for quantity in ("length", *ARM_COLUMNS):
                rows = []
                for p in sel:
                    length, arms = kth[(muscle, p.hip_flexion_deg, p.knee_angle_deg)]
                    k, r = (length, p.length) if quantity == "length" else (arms[quantity], p.arms[quantity])
                    tol = LENGTH_TOL if quantity == "length" else arm_tolerance(r)
                    rows.append((abs(k - r) / tol, abs(k - r), p, k, r))
                worst = max(rows, key=lambda t: t[0])
                out.append(PublishedAgreement(muscle, sweep_name + ("@seated" if seated_only else ""), quantity,
                                              len(rows), max(t[1] for t in rows), worst[0],
                                              (worst[2].hip_flexion_deg, worst[2].knee_angle_deg), worst[3],
                                              worst[4]))
    return out


# ---------------------------------------------------------------- signs

#: Expected moment-arm signs from anatomy (+1 / -1; absent = not asserted), Table 4.2 of the thesis (University of
#: Washington Radiology 2008) and, where that table's row is missing (gracilis, pectineus) or silent (the rectus
#: femoris's hip action, the adductors' adduction parts of adductor magnus), standard anatomy (Gray's Anatomy:
#: gracilis adducts the thigh and flexes the knee; pectineus adducts and flexes the thigh; rectus femoris flexes the
#: hip). Conventions: + = hip flexion, adduction, internal rotation, knee flexion.
#: Not asserted: rotations (Table 4.2's lateral rotation by the adductors and sartorius is a weak action whose sign
#: in the Rajagopal geometry depends on posture), the adductors' flexion/extension (Table 4.2: horizontal fibres
#: flex, vertical fibres extend, reversing with hip flexion), and the sartorius's adduction/abduction.
EXPECTED_SIGNS: dict[str, dict[str, dict[str, int]]] = {
    "neutral": {
        "knee_angle": {"vaslat": -1, "vasmed": -1, "vasint": -1, "vasti": -1, "recfem": -1,
                       "bflh": 1, "bfsh": 1, "semiten": 1, "semimem": 1, "grac": 1, "sart": 1},
        "hip_flexion": {"recfem": 1, "sart": 1, "pect": 1, "addlong": 1, "addbrev": 1,
                        "bflh": -1, "semiten": -1, "semimem": -1, "addmagIsch": -1},
        "hip_adduction": {"addmagProx": 1, "addmagMid": 1, "addmagDist": 1, "addmagIsch": 1, "addlong": 1,
                          "addbrev": 1, "pect": 1, "grac": 1},
    },
    # Seated (hip 90 deg, knee 90 deg): the knee actions and the hamstrings' hip extension persist; the hip flexors
    # rectus femoris and sartorius still flex; the adductors still adduct.
    "seated": {
        "knee_angle": {"vaslat": -1, "vasmed": -1, "vasint": -1, "vasti": -1, "recfem": -1,
                       "bflh": 1, "bfsh": 1, "semiten": 1, "semimem": 1, "grac": 1, "sart": 1},
        "hip_flexion": {"recfem": 1, "sart": 1, "bflh": -1, "semiten": -1, "semimem": -1, "addmagIsch": -1},
        "hip_adduction": {"addmagProx": 1, "addmagMid": 1, "addmagDist": 1, "addlong": 1, "addbrev": 1,
                          "pect": 1, "grac": 1},
    },
}


def sign_failures(gm: GeometryModel, posture_name: str, min_arm: float = 1e-3) -> list[str]:
    """Element/coordinate pairs whose moment arm has the wrong sign (or is below ``min_arm`` m) at a posture.

    Args:
        gm: the geometry model.
        posture_name: ``neutral`` or ``seated`` (:data:`EXPECTED_SIGNS`).
        min_arm: smallest magnitude that counts as a clear action [m].
    """
    if posture_name not in EXPECTED_SIGNS:
        raise ConfigError(f"posture must be one of {', '.join(EXPECTED_SIGNS)}, got {posture_name!r}")
    arms = moment_arms_at(gm, NEUTRAL if posture_name == "neutral" else SEATED_POSTURE)
    bad = []
    for (element, coord), r in arms.items():
        path = next(e.path for e in gm.layout.elements if e.name == element)
        sign = EXPECTED_SIGNS[posture_name].get(coord, {}).get(path)
        if sign is not None and not sign * r >= min_arm:
            bad.append(f"{element} {coord}: {1000 * r:+.1f} mm, expected {'+' if sign > 0 else '-'}")
    return bad


# ---------------------------------------------------------------- report

def segment_mass_rows() -> list[list]:
    """(segment, model kg, reference kg, difference kg) for the skeleton (reference: skeleton.toml, RAJ/G2392)."""
    d = anatomy.skeleton_data()
    model = build_skeleton(free_pelvis=False).compile()
    masses = segment_masses(model)
    rows = []
    for seg, m in masses.items():
        base = seg.rsplit("_", 1)[0] if seg != "pelvis" else "pelvis"
        ref = float(d[base]["mass"])
        rows.append([seg, f"{m:.6f}", f"{ref:.6f}", f"{m - ref:+.2e}"])
    return rows


def run(out: str | Path, parameter_sets: tuple[str, ...] = ("rajagopal2016", "thesis"),
        reference: str | Path | None = None) -> dict:
    """Write the validation outputs into ``out`` and return a summary.

    Files: ``segment_masses.csv``, ``muscle_lengths.csv`` (every element over every coordinate it crosses, with
    L_o and L/L_o: thesis set L_o = the element length in the seated reference posture, kth.body.model; Rajagopal set
    L/L_o = (L - tendon slack) / optimal fibre length), ``moment_arms.csv`` (kth beside OpenSim at every reference
    posture), ``agreement.csv`` (per muscle, sweep and quantity: worst error over its tolerance, over each sweep
    and over the seated range) and ``moment_arms_<sweep>.png``.

    Returns:
        ``{"continuity": {element: max jump m}, "agreement": [PublishedAgreement...], "seated": [...],
        "signs": {posture: [failures]}}`` for the first parameter set.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    points = load_published(reference)
    write_rows(out / "segment_masses.csv", ["segment", "model_kg", "reference_kg", "difference_kg"],
               segment_mass_rows())
    len_rows: list[list] = []
    summary: dict = {"continuity": {}, "agreement": [], "seated": [], "signs": {}}
    for k, pset in enumerate(parameter_sets):
        gm = build_geometry_model(pset)
        pose(gm, SEATED_POSTURE)
        seated_len = {e.name: float(gm.data.ten_length[gm.model.tendon(e.name).id]) for e in gm.layout.elements}
        arch = {e.name: e.arch for e in gm.layout.elements}
        for c in COORDINATES:
            sw = sweep(gm, c)
            for j, e in enumerate(sw.elements):
                a = arch[e]
                if pset == "thesis":
                    lo, lts = seated_len[e], 0.0
                else:
                    lo, lts = a.optimal_length, a.tendon_slack_length
                for i, ang in enumerate(sw.angles_deg):
                    length = sw.length[i, j]
                    len_rows.append([pset, e, c, f"{ang:.1f}", f"{length:.6f}", f"{lo:.6f}", f"{lts:.6f}",
                                     f"{(length - lts) / lo:.5f}"])
                if k == 0:
                    summary["continuity"][f"{e} {c}"] = float(sw.max_jump()[j])
        if k == 0:
            ref = reference_for(points, REFERENCE_MODELS[pset])
            kth = kth_at_published(gm, [p for pts in ref.values() for p in pts])
            summary["agreement"] = compare_published(gm, points, kth=kth)
            summary["seated"] = compare_published(gm, points, seated_only=True, kth=kth)
            summary["signs"] = {p: sign_failures(gm, p) for p in EXPECTED_SIGNS}
            arm_rows = [[p.model, m, p.sweep, f"{p.hip_flexion_deg:g}", f"{p.knee_angle_deg:g}",
                         f"{kth[(m, p.hip_flexion_deg, p.knee_angle_deg)][0]:.6f}", f"{p.length:.6f}",
                         *(f"{v:.6f}" for c in ARM_COLUMNS
                           for v in (kth[(m, p.hip_flexion_deg, p.knee_angle_deg)][1][c], p.arms[c]))]
                        for m, pts in sorted(ref.items()) if (m, pts[0].hip_flexion_deg, pts[0].knee_angle_deg) in kth
                        for p in pts]
            write_rows(out / "moment_arms.csv",
                       ["reference_model", "muscle", "sweep", "hip_flexion_deg", "knee_angle_deg", "kth_length_m",
                        "ref_length_m", *(f"{who}_{col}" for col in ARM_COLUMNS.values() for who in ("kth", "ref"))],
                       arm_rows)
            for sweep_name, coordinate in (("knee_hip0", "knee_angle"), ("knee_hip90", "knee_angle"),
                                           ("hip_knee90", "hip_flexion")):
                plot_published(out / f"moment_arms_{sweep_name}.png", ref, kth, sweep_name, coordinate)
    write_rows(out / "muscle_lengths.csv",
               ["parameter_set", "element", "coordinate", "angle_deg", "length_m", "optimal_length_m",
                "tendon_slack_m", "L_over_Lo"], len_rows)
    write_rows(out / "agreement.csv",
               ["muscle", "sweep", "quantity", "n", "max_error_m", "worst_over_tolerance", "worst_hip_deg",
                "worst_knee_deg", "kth_m", "ref_m", "passed"],
               [[a.muscle, a.sweep, a.quantity, a.n, f"{a.max_error:.6f}", f"{a.worst:.3f}", f"{a.worst_at[0]:g}",
                 f"{a.worst_at[1]:g}", f"{a.kth:.6f}", f"{a.ref:.6f}", a.passed]
                for a in summary["agreement"] + summary["seated"]])
    return summary


def plot_published(path: str | Path, ref: dict[str, list[PublishedPoint]],
                   kth: dict[tuple[str, float, float], tuple[float, dict[str, float]]], sweep_name: str,
                   coordinate: str) -> None:
    """One subplot per muscle: kth's moment arm about ``coordinate`` (solid) beside OpenSim's own model (dashed)
    along one reference sweep, with the tolerance band, mm vs deg."""
    from matplotlib.figure import Figure

    muscles = [m for m, pts in ref.items() if any(p.sweep == sweep_name for p in pts)]
    ncol = 4
    nrow = max(1, math.ceil(len(muscles) / ncol))
    fig = Figure(figsize=(4 * ncol, 2.6 * nrow))
    axes = fig.subplots(nrow, ncol, squeeze=False, sharex=True)
    xkey = "knee_angle_deg" if sweep_name.startswith("knee") else "hip_flexion_deg"
    for ax, m in zip(axes.ravel(), muscles):
        pts = sorted((p for p in ref[m] if p.sweep == sweep_name), key=lambda p: getattr(p, xkey))
        x = np.array([getattr(p, xkey) for p in pts])
        r = np.array([p.arms[coordinate] for p in pts])
        k = np.array([kth[(m, p.hip_flexion_deg, p.knee_angle_deg)][1][coordinate] for p in pts])
        tol = np.array([arm_tolerance(v) for v in r])
        ax.fill_between(x, 1000 * (r - tol), 1000 * (r + tol), color="0.85", lw=0, label="tolerance")
        ax.plot(x, 1000 * r, "k--", lw=1, label=f"OpenSim {pts[0].model}")
        ax.plot(x, 1000 * k, "-", label="kth")
        ax.set_title(m, fontsize=9)
        ax.axhline(0.0, color="0.7", lw=0.5)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(muscles):]:
        ax.set_visible(False)
    axes[0, 0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel(xkey.replace("_deg", " (deg)"))
    for ax in axes[:, 0]:
        ax.set_ylabel("moment arm (mm)")
    fig.suptitle(f"Moment arms about {coordinate} along {sweep_name}: kth (MuJoCo) vs OpenSim's published model",
                 fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
