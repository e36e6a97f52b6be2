"""Skeletal landmarks in OpenSim body frames, femur section geometry and the knee's coupled kinematics.

The visual bone meshes are kth.body.meshes (trimesh); scipy is imported where the knee couplings are fitted: importing
this module (the sides, mirroring, landmarks) stays cheap."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import numpy.typing as npt

from kth.data_files import load_toml
from kth.errors import ConfigError
from kth.sides import SIDES  # its home is kth.sides (the bottom layer, for kth.muscles); kept here for imports

# Reflection of the right side onto the left (OpenSim: z points right).
MIRROR = np.diag([1.0, 1.0, -1.0])
_MEDIAL_R = np.array([0.0, 0.0, -1.0])  # medial direction of the right leg


@functools.cache
def skeleton_data() -> dict[str, Any]:
    """Return the parsed ``kth/data/skeleton.toml`` (anthropometry with sources beside every number).

    Returns:
        The TOML tables as nested dicts; lengths in m, masses in kg, inertias in kg m^2.
    """
    return load_toml("skeleton.toml")


def check_side(side: str) -> str:
    """Return ``side`` if it is ``"r"`` or ``"l"``.

    Raises:
        ConfigError: naming the field ``side`` otherwise.
    """
    if side not in SIDES:
        raise ConfigError(f"side must be one of {SIDES}, got {side!r}")
    return side


def mirror_point(p: npt.ArrayLike, side: str) -> np.ndarray:
    """Map a right-side point (m) to ``side``: z -> -z on the left."""
    p = np.asarray(p, dtype=float)
    return p.copy() if check_side(side) == "r" else MIRROR @ p


def mirror_axis(a: npt.ArrayLike, side: str) -> np.ndarray:
    """Map a right-side rotation axis to ``side`` so that a positive angle means the same motion.

    A rotation axis is a pseudo-vector: under the reflection S it becomes -S a, e.g. hip adduction +x -> -x,
    hip rotation +y -> -y, flexion about z unchanged (as OpenSim's left leg).
    """
    a = np.asarray(a, dtype=float)
    return a.copy() if check_side(side) == "r" else -(MIRROR @ a)


def _unit(v: npt.ArrayLike) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def frame_from_z(z: npt.ArrayLike, x_hint: npt.ArrayLike) -> np.ndarray:
    """Right-handed rotation matrix (columns x, y, z) with z along ``z`` and x as near ``x_hint`` as possible."""
    z = _unit(z)
    x = np.asarray(x_hint, dtype=float)
    x = _unit(x - (x @ z) * z)
    return np.column_stack([x, np.cross(z, x), z])


@dataclass(frozen=True)
class FemurGeometry:
    """Landmarks and section cuts of one femur, in its OpenSim frame (origin = hip joint centre), metres.

    Attributes:
        head_radius: femoral head radius.
        neck_dir: unit vector along the neck axis from the neck base towards the head.
        neck_length: head centre to the shaft axis along the neck axis.
        neck_base: where the neck axis meets the shaft axis.
        neck_junction: where the neck cylinder leaves the head sphere, on the neck axis.
        neck_cut: centre of the neck section.
        neck_cut_z: section normal, pointing from the proximal piece (head) into the shaft piece (= -neck_dir).
        shaft_dir: unit vector along the anatomical shaft axis, pointing superiorly.
        mid_cut: centre of the midshaft section, on the shaft axis.
        mid_cut_z: section normal, pointing distally (from the shaft piece into the distal piece).
        knee_centre: tibia origin at knee 0 (Rajagopal's walker knee).
        knee_axis: unit knee flexion axis at knee 0 (positive rotation = flexion).
        condyles: the two condyle sphere centres (along the knee axis).
        trochanter: greater trochanter sphere centre.
        top_y: y of the top of the head; bottom_y: y of the distal condyles (top_y - femur length).
    """

    side: str
    head_radius: float
    neck_dir: np.ndarray
    neck_length: float
    neck_base: np.ndarray
    neck_junction: np.ndarray
    neck_cut: np.ndarray
    neck_cut_z: np.ndarray
    shaft_dir: np.ndarray
    mid_cut: np.ndarray
    mid_cut_z: np.ndarray
    knee_centre: np.ndarray
    knee_axis: np.ndarray
    condyles: tuple[np.ndarray, np.ndarray]
    trochanter: np.ndarray
    top_y: float
    bottom_y: float

    @property
    def neck_cut_frame(self) -> np.ndarray:
        """Rotation (columns x, y, z) of the neck-cut site: z = ``neck_cut_z``, x as anterior as possible."""
        return frame_from_z(self.neck_cut_z, [1.0, 0.0, 0.0])

    @property
    def mid_cut_frame(self) -> np.ndarray:
        """Rotation (columns x, y, z) of the midshaft-cut site: z = ``mid_cut_z``, x as anterior as possible."""
        return frame_from_z(self.mid_cut_z, [1.0, 0.0, 0.0])

    def piece_of(self, point: npt.ArrayLike) -> str:
        """Femur piece holding ``point`` (femur frame, m): ``"proximal"``, ``"shaft"`` or ``"distal"``.

        A point belongs to the proximal piece when it lies on the head side of the neck-cut plane, to the distal
        piece when it lies below the midshaft-cut plane, and to the shaft piece otherwise.
        """
        p = np.asarray(point, dtype=float)
        if (p - self.neck_cut) @ self.neck_cut_z < 0.0:
            return "proximal"
        if (p - self.mid_cut) @ self.mid_cut_z > 0.0:
            return "distal"
        return "shaft"


@functools.cache
def _femur_geometry_right() -> FemurGeometry:
    f = skeleton_data()["femur"]
    tibia = knee_kinematics("rajagopal2016")[0]  # the bone's landmarks: Rajagopal's knee centre
    knee = tibia.origin_at_0
    theta = math.radians(180.0 - f["neck_shaft_angle_deg"])  # angle between the neck (to the head) and shaft (up)
    version = math.radians(f["anteversion_deg"])
    neck_length = f["offset"] / math.sin(theta)  # the offset is the head's distance from the shaft axis
    # The shaft axis passes through the knee centre and the neck base, which itself depends on the shaft axis:
    # a fixed-point iteration converges in a few steps (the axis is ~6 deg off the femur y axis).
    s = np.array([0.0, 1.0, 0.0])
    for _ in range(50):
        medial = _unit(_MEDIAL_R - (_MEDIAL_R @ s) * s)  # medial, perpendicular to the shaft
        anterior = np.cross(medial, s)
        v = math.cos(version) * medial + math.sin(version) * anterior
        u = math.cos(theta) * s + math.sin(theta) * v
        base = -neck_length * u
        s_new = _unit(base - knee)
        if np.linalg.norm(s_new - s) < 1e-14:
            break
        s = s_new
    r_head = f["head_radius"]
    d_junction = math.sqrt(r_head**2 - f["neck_radius"] ** 2)
    d_cut = d_junction + f["neck_cut_fraction"] * (neck_length - d_junction)
    top_y = r_head
    bottom_y = top_y - f["length"]
    y_mid = top_y - f["mid_cut_fraction"] * f["length"]
    mid_cut = knee + (y_mid - knee[1]) / s[1] * s
    k = tibia.axes[2].axis  # the flexion axis (walker knee rotation1)
    half = f["bicondylar_width"] / 2.0 - f["condyle_radius"]
    medial = _unit(_MEDIAL_R - (_MEDIAL_R @ s) * s)
    trochanter = base + f["trochanter_rise"] * s - f["trochanter_lateral"] * medial
    return FemurGeometry(
        side="r",
        head_radius=r_head,
        neck_dir=u,
        neck_length=neck_length,
        neck_base=base,
        neck_junction=-d_junction * u,
        neck_cut=-d_cut * u,
        neck_cut_z=-u,
        shaft_dir=s,
        mid_cut=mid_cut,
        mid_cut_z=-s,
        knee_centre=knee,
        knee_axis=k,
        condyles=(knee + half * k, knee - half * k),
        trochanter=trochanter,
        top_y=top_y,
        bottom_y=bottom_y,
    )


def femur_geometry(side: str = "r") -> FemurGeometry:
    """Femur landmarks and cuts for ``side`` (``"r"`` or ``"l"``), in that femur's OpenSim frame.

    Built from the femoral offset [M], the neck-shaft angle 129.2 deg and anteversion 9.7 deg (Toogood 2009 [C]),
    the Rajagopal knee centre [C] and the femur length 0.453 m [C]; see ``kth/data/skeleton.toml``.
    The left femur mirrors the right (z -> -z); its knee axis is mirrored as a rotation axis.
    """
    g = _femur_geometry_right()
    if check_side(side) == "r":
        return g
    m = MIRROR
    return FemurGeometry(
        side="l",
        head_radius=g.head_radius,
        neck_dir=m @ g.neck_dir,
        neck_length=g.neck_length,
        neck_base=m @ g.neck_base,
        neck_junction=m @ g.neck_junction,
        neck_cut=m @ g.neck_cut,
        neck_cut_z=m @ g.neck_cut_z,
        shaft_dir=m @ g.shaft_dir,
        mid_cut=m @ g.mid_cut,
        mid_cut_z=m @ g.mid_cut_z,
        knee_centre=m @ g.knee_centre,
        knee_axis=mirror_axis(g.knee_axis, "l"),
        condyles=(m @ g.condyles[0], m @ g.condyles[1]),
        trochanter=m @ g.trochanter,
        top_y=g.top_y,
        bottom_y=g.bottom_y,
    )


#: Order of the polynomials that tie a coupled knee joint to knee_angle: MuJoCo's <equality joint> is a quartic.
COUPLING_ORDER = 4


@dataclass(frozen=True)
class CoupledAxis:
    """One degree of freedom of a knee body driven by the knee angle (right side, femur-frame directions).

    Attributes:
        name: the OpenSim TransformAxis it reproduces (``translation1`` ... ``rotation3``).
        kind: ``"slide"`` (m) or ``"hinge"`` (rad).
        axis: unit direction (slide) or rotation axis (hinge) in the femur frame at knee 0.
        knots: the spline's knee angles (rad); values: its values there.
        poly: coefficients a1..a4 of value(q) - value(0) = a1 q + ... + a4 q^4, least squares through the knots
            with the knot at 0 exact (MuJoCo's ``<equality joint>`` polycoef, a0 = 0).
        driver: True for the knee angle itself (rotation1 of the knee, value = q).
    """

    name: str
    kind: str
    axis: np.ndarray
    knots: np.ndarray
    values: np.ndarray
    poly: np.ndarray
    driver: bool = False

    @property
    def ref(self) -> float:
        """The value at knee 0 (the joint's MuJoCo ``ref``)."""
        return float(self.values[0])

    def value(self, q: npt.ArrayLike) -> np.ndarray:
        """The fitted value at knee angle(s) ``q`` (rad)."""
        q = np.asarray(q, dtype=float)
        # asarray: sum() of an empty or scalar series is a float; the declared type is an array.
        return np.asarray(self.ref + sum(c * q ** (i + 1) for i, c in enumerate(self.poly)))

    def slope(self, q: npt.ArrayLike) -> np.ndarray:
        """d value / d q of the fitted polynomial at ``q``."""
        q = np.asarray(q, dtype=float)
        return np.asarray(sum((i + 1) * c * q**i for i, c in enumerate(self.poly)))

    @property
    def fit_error(self) -> float:
        """Largest |fit - knot value| over the knots (m or rad)."""
        return float(np.max(np.abs(self.value(self.knots) - self.values)))


@dataclass(frozen=True)
class CoupledBody:
    """A body carried by the knee angle: its pose at knee 0 and its joints in MuJoCo order (right side).

    ``origin_at_0`` and ``rotation_at_0`` place the body in the femur frame at knee 0; ``anchor`` is the point the
    hinges turn about, in the femur frame at knee 0. The slides come first (OpenSim translates the child along the
    joint frame's axes fixed in the parent), then the hinges in OpenSim's rotation order (body-fixed).
    """

    body: str
    origin_at_0: np.ndarray
    rotation_at_0: np.ndarray
    anchor: np.ndarray
    axes: tuple[CoupledAxis, ...]


def _euler_xyz(angles: list[float]) -> np.ndarray:
    """Rotation matrix of OpenSim's x-y-z body-fixed Euler angles (rad)."""
    a, b, c = (float(x) for x in angles)
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    return rx @ ry @ rz


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _coupled(name: str, kind: str, axis: npt.ArrayLike, knots: npt.ArrayLike, values: npt.ArrayLike,
             driver: bool = False, q_max: float | None = None) -> CoupledAxis:
    """A coupled axis following a spline through (knots, values), fitted over [0, q_max] (default: the last knot)."""
    x = np.asarray(knots, dtype=float)
    y = np.asarray(values, dtype=float)
    if driver:
        poly = np.array([1.0] + [0.0] * (COUPLING_ORDER - 1))
    else:
        poly = _minimax_poly(x, y, float(x[-1]) if q_max is None else q_max)
    return CoupledAxis(name, kind, _unit(axis), x, y, poly, driver)


def _polynomial(name: str, kind: str, axis: npt.ArrayLike, coefficients: list[float], q_max: float) -> CoupledAxis:
    """A coupled axis that is an OpenSim PolynomialFunction (``coefficients`` highest power first, at most quartic):
    MuJoCo's ``<equality joint>`` takes it exactly. Its knots are a 1 deg grid over [0, q_max] (for fit_error: 0)."""
    c = np.asarray(coefficients, dtype=float)[::-1]  # c0, c1, ...
    if len(c) > COUPLING_ORDER + 1:
        raise ConfigError(f"knee coupling {name}: a polynomial of degree {len(c) - 1} exceeds MuJoCo's quartic")
    q = np.linspace(0.0, q_max, int(round(math.degrees(q_max))) + 1)
    poly = np.zeros(COUPLING_ORDER)
    poly[: len(c) - 1] = c[1:]
    values = sum(ci * q**i for i, ci in enumerate(c))
    return CoupledAxis(name, kind, _unit(axis), q, np.asarray(values, dtype=float), poly)


#: How much more pose error than the best quartic the fit may take to get the slopes right [A]: the slopes (the
#: coupled joints' rates per unit knee angle) enter every knee moment arm, and the best-value fit's slopes are worst
#: at the range's end (patella rotation 0.235 rad/rad off at 120 deg: the quadriceps' knee moment arm 6 mm off).
SLOPE_TRADE = 1.2
#: Lowest knee angle at which the slopes are fitted (rad), up to the range's end: the crash range (seated knee
#: 60-120 deg, issue 14) with margin.
SLOPE_FROM = math.radians(40.0)


def _spline(knots: np.ndarray, values: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Value and slope of OpenSim's SimmSpline at ``q``: scipy's not-a-knot cubic through the knots [D: the two agree
    within 3.2e-6 rad over the patella rotation, measured with OpenSim 4.6, docs/results.md 'Knee kinematics'],
    extended beyond the last knot along its end slope, as OpenSim extends it [D: measured with OpenSim 4.6, within
    1e-5 m of the patella translation at 140 deg]."""
    from scipy.interpolate import CubicSpline

    cs = CubicSpline(knots, values, bc_type="not-a-knot")
    end = float(knots[-1])
    inside = q <= end
    v = np.where(inside, cs(np.minimum(q, end)), values[-1] + cs(end, 1) * (q - end))
    dv = np.where(inside, cs(np.minimum(q, end), 1), cs(end, 1))
    return np.asarray(v, dtype=float), np.asarray(dv, dtype=float)


def _minimax_poly(knots: np.ndarray, values: np.ndarray, q_max: float) -> np.ndarray:
    """Coefficients a1..a4 of the quartic through (0, 0) that follows the spline ``values(knots) - values(0)``.

    Two linear programmes on a 0.25 deg grid over [0, q_max]: the smallest largest value error E (minimax), then,
    with the value error held within :data:`SLOPE_TRADE` x E, the smallest largest slope error from
    :data:`SLOPE_FROM` to q_max.
    """
    from scipy.optimize import linprog

    q = np.linspace(knots[0], q_max, int(round(math.degrees(q_max - knots[0]) / 0.25)) + 1)
    v, dv = _spline(knots, values, q)
    v = v - values[0]
    basis = np.stack([q ** (i + 1) for i in range(COUPLING_ORDER)], axis=1)
    dbasis = np.stack([(i + 1) * q**i for i in range(COUPLING_ORDER)], axis=1)
    n = basis.shape[1]
    ones, zeros = np.ones((len(q), 1)), np.zeros((len(q), 1))
    free = [(None, None)] * n + [(0.0, None)]
    best = linprog(np.r_[np.zeros(n), 1.0], A_ub=np.block([[basis, -ones], [-basis, -ones]]), b_ub=np.r_[v, -v],
                   bounds=free, method="highs")
    if not best.success:  # pragma: no cover - a bounded feasible LP always solves
        raise RuntimeError(f"knee coupling fit failed: {best.message}")
    bound = SLOPE_TRADE * float(best.x[-1]) + 1e-12
    m = q >= SLOPE_FROM - 1e-12
    om = np.ones((int(m.sum()), 1))
    res = linprog(np.r_[np.zeros(n), 1.0],
                  A_ub=np.block([[basis, zeros], [-basis, zeros], [dbasis[m], -om], [-dbasis[m], -om]]),
                  b_ub=np.r_[v + bound, bound - v, dv[m], -dv[m]], bounds=free, method="highs")
    if not res.success:  # pragma: no cover - the first fit is feasible
        raise RuntimeError(f"knee coupling fit failed: {res.message}")
    return np.asarray(res.x[:n], dtype=float)


#: The knee geometries kth builds (kth/data/skeleton.toml): Rajagopal 2016's walker knee and Lai et al. 2017's
#: high-flexion version of it (RajagopalLaiUhlrich2023). The femur, patella track and every bone are shared.
KNEE_GEOMETRIES: tuple[str, ...] = ("rajagopal2016", "rajagopal_lai2023")
_KNEE_TABLES = {"rajagopal2016": "knee", "rajagopal_lai2023": "knee_lai2023"}


def check_geometry(geometry: str) -> str:
    """Return ``geometry`` if it is a known knee geometry, else raise ConfigError naming the field."""
    if geometry not in KNEE_GEOMETRIES:
        raise ConfigError(f"geometry must be one of {', '.join(KNEE_GEOMETRIES)}, got {geometry!r}")
    return geometry


def knee_range(geometry: str = "rajagopal2016") -> tuple[float, float]:
    """The knee_angle range of a geometry (rad): Rajagopal 0-120 deg, Lai 0-140 deg."""
    k = skeleton_data()[_KNEE_TABLES[check_geometry(geometry)]]
    lo, hi = k.get("range", skeleton_data()["femur"]["knee_range"])
    return float(lo), float(hi)


@functools.cache
def knee_kinematics(geometry: str = "rajagopal2016") -> tuple[CoupledBody, CoupledBody]:
    """Rajagopal's walker knee (tibia) and patellofemoral joint (patella), right side, as coupled bodies.

    Tibia: at knee 0 its frame is the femur's (both offset frames share one orientation R) with its origin at
    parent_offset - child_offset; joints: slides along the joint frame's axes (Rajagopal 2016: R y and R z; Lai: R x,
    R y and R z), the flexion hinge about R x (``knee_angle``, the driver) and hinges about R z and R y (rotation2,
    3), all through the joint origin (parent_offset). Patella: origin at parent_offset + (tx, ty, tz)(0), turned by
    rz(0) about femur z; slides along femur x and y, hinge about femur z through its origin. Every coupled axis
    follows knee_angle by its quartic (:class:`CoupledAxis`): fitted to Rajagopal's splines, or Lai's polynomials
    themselves. The left side mirrors z (axes by :func:`mirror_axis`, points by :func:`mirror_point`), so that equal
    values mean the mirrored motion, as Rajagopal's left knee.
    """
    d = skeleton_data()
    k = d[_KNEE_TABLES[check_geometry(geometry)]]
    q_max = knee_range(geometry)[1]
    r = _euler_xyz(k["orientation"])
    ex, ey, ez = r[:, 0], r[:, 1], r[:, 2]
    parent = np.asarray(k["parent_offset"], dtype=float)
    flexion = _coupled("rotation1", "hinge", ex, [0.0, q_max], [0.0, q_max], driver=True)
    axes: tuple[CoupledAxis, ...]
    if geometry == "rajagopal2016":
        axes = (
            _coupled("translation1", "slide", ey, k["knots"], k["translation1_y"]),
            _coupled("translation2", "slide", ez, k["knots"], k["translation2_z"]),
            flexion,
            _coupled("rotation2", "hinge", ez, k["knots"], k["rotation2_z"]),
            _coupled("rotation3", "hinge", ey, k["knots"], k["rotation3_y"]),
        )
    else:
        axes = (
            _polynomial("translation1", "slide", ex, k["translation1_x"], q_max),
            _polynomial("translation2", "slide", ey, k["translation2_y"], q_max),
            _polynomial("translation3", "slide", ez, k["translation3_z"], q_max),
            flexion,
            _polynomial("rotation2", "hinge", ez, k["rotation2_z"], q_max),
            _polynomial("rotation3", "hinge", ey, k["rotation3_y"], q_max),
        )
    # The joint frame's origin at knee 0 (translations' values at 0 included: Lai's are ~1e-5 m, not 0).
    t0 = sum((a.ref * a.axis for a in axes if a.kind == "slide"), np.zeros(3))
    tibia = CoupledBody(body="tibia", origin_at_0=parent + t0 - np.asarray(k["child_offset"], dtype=float),
                        rotation_at_0=np.eye(3), anchor=parent + t0, axes=axes)
    t = d["patella"]["track"]
    p_parent = np.asarray(t["parent_offset"], dtype=float)
    origin = p_parent + np.array([t["translation1_x"][0], t["translation2_y"][0], t["translation3_z"]])
    # The patella's splines end at 120 deg in both models; beyond, OpenSim extends them linearly, with a kink in the
    # curvature that one quartic over 0-140 deg cannot follow (quadriceps' knee moment arms 3x their tolerance from
    # 115 deg on, measured). The fit keeps to the splines' 0-120 deg, the seated crash range; beyond 120 deg (Lai's
    # high flexion) the quartic extrapolates (docs/results.md, 'Muscle geometry').
    patella = CoupledBody(
        body="patella",
        origin_at_0=origin,
        rotation_at_0=_rot_z(float(t["rotation1_z"][0])),
        anchor=origin,
        axes=(
            _coupled("translation1", "slide", [1.0, 0.0, 0.0], t["knots"], t["translation1_x"]),
            _coupled("translation2", "slide", [0.0, 1.0, 0.0], t["knots"], t["translation2_y"]),
            _coupled("rotation1", "hinge", [0.0, 0.0, 1.0], t["knots"], t["rotation1_z"]),
        ),
    )
    return tibia, patella


def knee_joint_names(side: str, geometry: str = "rajagopal2016") -> dict[str, list[str]]:
    """MuJoCo joint names of the coupled knee bodies of ``side``, in joint order (``"tibia"``, ``"patella"``).

    The flexion hinge is Rajagopal's ``knee_angle_<s>``; the tibia's coupled joints are
    ``knee_angle_<s>_<axis>`` and the patella's ``knee_angle_<s>_beta_<axis>`` (the OpenSim TransformAxis names,
    as MyoSuite's converted Rajagopal models name them).
    """
    check_side(side)
    tibia, patella = knee_kinematics(geometry)
    return {
        "tibia": [f"knee_angle_{side}" if a.driver else f"knee_angle_{side}_{a.name}" for a in tibia.axes],
        "patella": [f"knee_angle_{side}_beta_{a.name}" for a in patella.axes],
    }


def combine_inertia(parts: list[tuple[float, npt.ArrayLike, npt.ArrayLike]]) -> tuple[float, np.ndarray, np.ndarray]:
    """Combine point masses with diagonal inertias into one body by the parallel-axis theorem.

    Args:
        parts: (mass kg, COM m, principal inertia about that COM in body axes kg m^2) per part.

    Returns:
        Total mass (kg), COM (m) and the full 3x3 inertia tensor about that COM (kg m^2).
    """
    mass: float = sum(p[0] for p in parts)
    com = cast(np.ndarray, sum(p[0] * np.asarray(p[1], dtype=float) for p in parts) / mass)
    inertia = np.zeros((3, 3))
    for m, c, diag in parts:
        d = np.asarray(c, dtype=float) - com
        inertia += np.diag(np.asarray(diag, dtype=float)) + m * ((d @ d) * np.eye(3) - np.outer(d, d))
    return mass, com, inertia
