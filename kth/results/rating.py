"""``kth compare-test``: a kth run's ISO-MME channels against a measured test's, rated with ISO/TS 18571.

The test is the reference, the run the comparison (ISO/TS 18571 rates a model's signal against the test's). Each
side is an ISO-MME folder (ISO/TS 13499), a kth run folder (its ``isomme/``) or a CSV table (:func:`read_csv_test`).

* Matching: by the 16-character ISO code (``ignore_dummy``: with fine location 3, the dummy or human-model type, left
  out, so that kth's VH channels meet a Hybrid III's H3 ones). Channels of one side only are listed, not dropped.
* Units: the run's channel is converted into the test's unit where both are units of one quantity (N and kN, m/s^2
  and g, ...); other pairs are not rated, with the reason.
* Time alignment (``align``): ``"zero"`` (default): both at their own t = 0, the ISO-MME "Time of first sample"
  axis (a lab's time zero is its trigger, kth's the pulse's start or the impactor's release). ``"first-contact"``:
  the run's channel shifted so that its first crossing of ``threshold`` x its own peak |value| falls on the test's
  (per channel, each at its own threshold).
* The rated window: where both channels have samples (and within ``start``/``end``). Two records sampled at 10 kHz
  and offset by whole samples (kth's, most labs') are rated on their own samples; others are resampled onto a 10 kHz
  grid by linear interpolation: the package requires 10 kHz (its slope rating's central differences use dt = 1e-4
  s), and ISO/TS 18571 rates two curves on one time axis.
* Ratings: corridor, phase, magnitude, slope and the overall score of ISO/TS 18571 with its default parameters, by the
  ``objective-rating-metrics`` package (VSI TU Graz, the implementation pyisomme uses), unrounded.
"""

from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from kth import isomme
from kth.errors import ConfigError, KthError

#: The package's sampling interval [s]: ISO18571's slope rating differentiates with dt = 1e-4 s (10 kHz).
RATING_DT = 1e-4
#: Fewest samples of a rated window: the slope rating smooths over 9 samples [A: twice that, and a margin].
MIN_SAMPLES = 20
#: The alignment rules.
ALIGNS = ("zero", "first-contact")
#: Default first-contact threshold: the fraction of a channel's peak |value| whose first crossing is aligned [A].
THRESHOLD = 0.1
#: The rating's components, in ISO/TS 18571's order, then the overall score.
SCORES = ("corridor", "phase", "magnitude", "slope", "overall")
#: Units kth converts between: unit -> (quantity's unit, factor to it) [C: g is standard gravity, 9.80665 m/s^2].
UNITS: dict[str, tuple[str, float]] = {
    "N": ("N", 1.0), "kN": ("N", 1e3), "Nm": ("Nm", 1.0), "N*m": ("Nm", 1.0), "N.m": ("Nm", 1.0),
    "kNm": ("Nm", 1e3), "m/s^2": ("m/s^2", 1.0), "m/(s*s)": ("m/s^2", 1.0), "m/s2": ("m/s^2", 1.0),
    "g": ("m/s^2", 9.80665), "G": ("m/s^2", 9.80665), "Pa": ("Pa", 1.0), "kPa": ("Pa", 1e3), "MPa": ("Pa", 1e6),
    "m": ("m", 1.0), "mm": ("m", 1e-3), "m/s": ("m/s", 1.0), "km/h": ("m/s", 1 / 3.6),
}
#: The files ``write_outputs`` writes.
FILES = ("rating.csv", "rating.json", "compare_test.png")


@dataclass(frozen=True)
class Signal:
    """One channel of a side: its code, name, unit and samples at times ``t`` [s] (increasing)."""

    code: str
    name: str
    unit: str
    t: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class Side:
    """A test or a run: where it came from, its test number (or file name) and its channels."""

    path: str
    label: str
    signals: list[Signal]


@dataclass
class ChannelRating:
    """One matched channel rated: the window, the run's shift, the scores and the curves rated (the test's unit)."""

    code: str
    run_code: str
    name: str
    unit: str
    t_start_s: float
    t_end_s: float
    samples: int
    shift_s: float
    unit_factor: float
    scores: dict[str, float]
    t: np.ndarray = field(repr=False)
    reference: np.ndarray = field(repr=False)
    comparison: np.ndarray = field(repr=False)


@dataclass
class Comparison:
    """A run against a test: the rated channels, those of one side only, and those matched but not rated (why)."""

    run: Side
    test: Side
    align: str
    threshold: float
    rated: list[ChannelRating]
    only_in_run: list[str]
    only_in_test: list[str]
    not_rated: dict[str, str]
    package: str


def _signals(test: isomme.IsoMmeTest) -> list[Signal]:
    return [Signal(c.iso_code, c.name, c.unit, c.time, np.asarray(c.values, dtype=float)) for c in test.channels]


def read_side(path: str | Path, field_name: str) -> Side:
    """A side: an ISO-MME folder, a kth run folder (its ``isomme/``; a finished one, kth.results.run_folder) or a CSV
    table (:func:`read_csv_test`).

    Raises:
        ConfigError: Anything else, or a file that does not read (one line, naming ``field_name`` and the path).
    """
    from kth.results import run_folder

    p = Path(path)
    if p.is_file():
        if p.suffix.lower() != ".csv":
            raise ConfigError(f"{field_name}: {p} is a file but not a .csv table; give a CSV (t_s,<ISO code>,...), an "
                              "ISO-MME folder or a kth run folder")
        return Side(str(p), p.stem, read_csv_test(p, field_name))
    if not p.is_dir():
        raise ConfigError(f"{field_name}: {p} does not exist")
    root = p
    if not any(p.glob("*.mme")) and not any(p.glob("*.MME")):
        if (p / run_folder.MARKER).is_file():
            run_folder.check_run(p, ("sled", "impact"), field_name)
        if not (p / "isomme").is_dir():
            raise ConfigError(f"{field_name}: {p} holds no .mme file and no isomme/ folder: not an ISO-MME test "
                              "(an impact run written before kth exported ISO-MME: run it again)")
        root = p / "isomme"
    try:
        test = isomme.read_isomme(root)
    except ConfigError as e:
        raise ConfigError(f"{field_name}: {e}") from None
    except (OSError, ValueError) as e:
        raise ConfigError(f"{field_name}: {root} does not read as ISO-MME ({type(e).__name__}: {e})") from None
    return Side(str(p), test.test_name, _signals(test))


_UNIT_IN_HEADER = re.compile(r"^\s*(\S+)\s*\[(.*)\]\s*$")


def read_csv_test(path: str | Path, field_name: str = "TEST") -> list[Signal]:
    """A test as a CSV table: a header ``t_s,<ISO code>,<ISO code>,...``, the units either in a second row (``s,N,kN,
    ...``) or in the header (``11FEMRLE00H3FOZB [kN]``), then one row of numbers per sample; times in s, increasing;
    values in the SAE J211 sign, as an ISO-MME channel's (femur compression negative).

    Raises:
        ConfigError: One line naming the file, and the column or line: no time column, a bad code or unit, a missing
            or non-numeric value, times not increasing, a code given twice, fewer than two rows.
    """
    p = Path(path)
    where = f"{field_name}: {p}"
    try:
        with open(p, newline="", encoding="utf-8-sig") as f:
            rows = [r for r in csv.reader(f) if any(c.strip() for c in r)]
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise ConfigError(f"{where}: cannot read it ({type(e).__name__}: {e})") from None
    if not rows:
        raise ConfigError(f"{where}: empty; expected a header t_s,<ISO code>,...")
    head = [c.strip() for c in rows[0]]
    in_header = [_UNIT_IN_HEADER.match(c) for c in head]
    if all(in_header[1:]) and len(head) > 1:
        names = [m.group(1) if m else c for m, c in zip(in_header, head)]
        units = [m.group(2).strip() if m else "s" for m, c in zip(in_header, head)]
        body, first_line = rows[1:], 2
    else:
        names = head
        if len(rows) < 2:
            raise ConfigError(f"{where}: no units; give them in a second row (s,N,...) or in the header (CODE [N])")
        units = [c.strip() for c in rows[1]]
        try:
            [float(c) for c in units]
        except ValueError:
            pass
        else:
            raise ConfigError(f"{where}: no units; give them in a second row (s,N,...) or in the header (CODE [N])")
        body, first_line = rows[2:], 3
    if not names or names[0] not in ("t_s", "t", "time_s"):
        raise ConfigError(f"{where}: column 1 is {names[0]!r}; the first column is the time, t_s [s]")
    if len(names) < 2:
        raise ConfigError(f"{where}: no channel columns after t_s")
    if len(units) != len(names):
        raise ConfigError(f"{where}: the units row has {len(units)} cells for {len(names)} columns")
    if units[0] not in ("s", ""):
        raise ConfigError(f"{where}: column 1 (t_s) has unit {units[0]!r}; times are in s")
    codes = []
    for i, (name, unit) in enumerate(zip(names[1:], units[1:]), start=2):
        try:
            codes.append(isomme.validate_code(name))
        except ConfigError as e:
            raise ConfigError(f"{where}: column {i}: {e}") from None
        if not unit:
            raise ConfigError(f"{where}: column {i} ({name}) has no unit")
    twice = sorted({c for c in codes if codes.count(c) > 1})
    if twice:
        raise ConfigError(f"{where}: {', '.join(twice)} given in more than one column")
    if len(body) < 2:
        raise ConfigError(f"{where}: fewer than two rows of samples")
    data = np.empty((len(body), len(names)))
    for k, row in enumerate(body):
        if len(row) != len(names):
            raise ConfigError(f"{where}: line {first_line + k} has {len(row)} cells for {len(names)} columns")
        for j, cell in enumerate(row):
            try:
                v = float(cell)
            except ValueError:
                raise ConfigError(f"{where}: line {first_line + k}, column {j + 1} ({names[j]}): {cell!r} is not a "
                                  "number") from None
            if not math.isfinite(v):
                raise ConfigError(f"{where}: line {first_line + k}, column {j + 1} ({names[j]}): {cell!r} is not "
                                  "finite")
            data[k, j] = v
    t = data[:, 0]
    if np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise ConfigError(f"{where}: line {first_line + k + 1}: t_s {t[k + 1]:g} does not increase")
    return [Signal(code, code, unit, t, data[:, j]) for j, (code, unit) in enumerate(zip(codes, units[1:]), start=1)]


def _key(code: str, ignore_dummy: bool) -> str:
    return code[:10] + "??" + code[12:] if ignore_dummy else code


def _factor(run_unit: str, test_unit: str) -> float | None:
    """The factor that takes the run's unit into the test's; None: not units of one quantity kth knows."""
    if run_unit == test_unit:
        return 1.0
    a, b = UNITS.get(run_unit.strip()), UNITS.get(test_unit.strip())
    if a is None or b is None or a[0] != b[0]:
        return None
    return a[1] / b[1]


def first_crossing(t: np.ndarray, y: np.ndarray, threshold: float) -> float | None:
    """The time of the first sample whose |value| reaches ``threshold`` x the record's peak |value| (None: all zero)."""
    peak = float(np.max(np.abs(y)))
    if peak == 0.0:
        return None
    return float(t[int(np.flatnonzero(np.abs(y) >= threshold * peak)[0])])


def window(reference_t: np.ndarray, comparison_t: np.ndarray, start: float | None = None,
           end: float | None = None) -> np.ndarray:
    """The 10 kHz grid of the times both records cover (within ``start``/``end``): t0 + k RATING_DT, t0 their common
    start (the grid of a record sampled at 10 kHz from t0 is its own time axis, bit for bit)."""
    t0 = max(float(reference_t[0]), float(comparison_t[0]), -math.inf if start is None else start)
    t1 = min(float(reference_t[-1]), float(comparison_t[-1]), math.inf if end is None else end)
    if t1 < t0:
        return np.empty(0)
    n = int(math.floor((t1 - t0) / RATING_DT * (1 + 1e-12) + 1e-9)) + 1
    return t0 + RATING_DT * np.arange(n)


def _on_10khz(t: np.ndarray) -> bool:
    d = np.diff(t)
    return d.size > 0 and bool(np.all(np.abs(d - RATING_DT) <= 1e-6 * RATING_DT))


def _common_samples(rt: np.ndarray, ct: np.ndarray, start: float | None,
                    end: float | None) -> tuple[tuple[int, int], int] | None:
    """((first reference sample, first comparison sample), count) of the samples two 10 kHz records share: both
    sampled at RATING_DT and offset by a whole number of samples (to 1e-6 of one), within ``start``/``end``; None:
    they are not, and are resampled (``window``)."""
    if not (_on_10khz(rt) and _on_10khz(ct)):
        return None
    off = (float(ct[0]) - float(rt[0])) / RATING_DT
    k = round(off)
    if abs(off - k) > 1e-6:
        return None
    i0, j0 = max(k, 0), max(-k, 0)  # reference sample i0 is comparison sample j0
    n = min(rt.size - i0, ct.size - j0)
    if n <= 0:
        return (0, 0), 0
    tol = 1e-6 * RATING_DT
    if start is not None:
        skip = max(int(np.searchsorted(rt[i0:i0 + n], start - tol)), 0)
        i0, j0, n = i0 + skip, j0 + skip, n - skip
    if end is not None and n > 0:
        n = int(np.searchsorted(rt[i0:i0 + n], end + tol, side="right"))
    return (i0, j0), max(n, 0)


def iso18571(reference: np.ndarray, comparison: np.ndarray, t: np.ndarray | None = None) -> dict[str, float]:
    """ISO/TS 18571's corridor, phase, magnitude, slope and overall ratings of ``comparison`` against ``reference``
    (one 10 kHz time axis, ``t``), unrounded, by the objective-rating-metrics package with the standard's defaults.

    Raises:
        KthError: The package is not installed.
    """
    try:
        from objective_rating_metrics.rating import ISO18571
    except ImportError:
        raise KthError("kth compare-test needs the objective-rating-metrics package (ISO/TS 18571): pip install "
                       "'objective-rating-metrics>=1.3,<2'") from None
    t = RATING_DT * np.arange(len(reference)) if t is None else t
    r = ISO18571(reference_curve=np.column_stack([t, reference]), comparison_curve=np.column_stack([t, comparison]))
    return {"corridor": float(r.corridor_rating(ndigits=-1)), "phase": float(r.phase_rating(ndigits=-1)),
            "magnitude": float(r.magnitude_rating(ndigits=-1)), "slope": float(r.slope_rating(ndigits=-1)),
            "overall": float(r.overall_rating(ndigits=-1))}


def package_version() -> str:
    """The rating package and its version (``objective-rating-metrics 1.3``; ``not installed``)."""
    from importlib import metadata

    try:
        return f"objective-rating-metrics {metadata.version('objective-rating-metrics')}"
    except metadata.PackageNotFoundError:
        return "objective-rating-metrics not installed"


def compare(run: Side, test: Side, *, align: str = "zero", threshold: float = THRESHOLD,
            start: float | None = None, end: float | None = None, ignore_dummy: bool = False) -> Comparison:
    """Rate every channel of ``run`` that ``test`` has too (module docstring: matching, units, alignment, window).

    Raises:
        ConfigError: A bad ``align``, ``threshold``, ``start``/``end`` (named as the command's options), or a side
            whose codes collide when ``ignore_dummy`` drops their dummy type.
    """
    if align not in ALIGNS:
        raise ConfigError(f"--align {align!r} is not valid; valid: {', '.join(ALIGNS)}")
    if not (math.isfinite(threshold) and 0.0 < threshold < 1.0):
        raise ConfigError(f"--threshold must be a fraction of the peak in (0, 1), got {threshold}")
    for name, v in (("--start", start), ("--end", end)):
        if v is not None and not math.isfinite(v):
            raise ConfigError(f"{name} must be a finite time [s], got {v}")
    if start is not None and end is not None and end <= start:
        raise ConfigError(f"--end ({end} s) must be after --start ({start} s)")
    by_key: list[dict[str, Signal]] = []
    for side, opt in ((run, "RUN_DIR"), (test, "TEST")):
        keyed: dict[str, Signal] = {}
        for s in side.signals:
            k = _key(s.code, ignore_dummy)
            if k in keyed:
                raise ConfigError(f"{opt}: {keyed[k].code} and {s.code} are one channel without their dummy type; "
                                  "rate without --ignore-dummy")
            keyed[k] = s
        by_key.append(keyed)
    runs, tests = by_key
    rated, not_rated = [], {}
    for k, ref in tests.items():
        if k not in runs:
            continue
        cmp_ = runs[k]
        factor = _factor(cmp_.unit, ref.unit)
        if factor is None:
            not_rated[ref.code] = f"units differ: the run's {cmp_.unit!r}, the test's {ref.unit!r}"
            continue
        shift = 0.0
        if align == "first-contact":
            a, b = first_crossing(ref.t, ref.y, threshold), first_crossing(cmp_.t, cmp_.y, threshold)
            if a is None or b is None:
                not_rated[ref.code] = f"no first contact: the {'test' if a is None else 'run'}'s channel is zero"
                continue
            shift = a - b
        ct = cmp_.t + shift
        same = _common_samples(ref.t, ct, start, end)
        if same is not None:  # both on one 10 kHz grid already: their own samples, not interpolated
            (i0, j0), n = same
            grid, r, c = ref.t[i0:i0 + n], ref.y[i0:i0 + n], cmp_.y[j0:j0 + n] * factor
        else:
            grid = window(ref.t, ct, start, end)
            r, c = np.interp(grid, ref.t, ref.y), np.interp(grid, ct, cmp_.y) * factor
        if grid.size < MIN_SAMPLES:
            not_rated[ref.code] = (f"{grid.size} samples at 10 kHz where both have data (fewer than {MIN_SAMPLES}): "
                                   f"the test {ref.t[0]:g}..{ref.t[-1]:g} s, the run {ct[0]:g}..{ct[-1]:g} s")
            continue
        if float(np.ptp(r)) == 0.0:
            not_rated[ref.code] = "the test's channel is constant over the window: ISO/TS 18571 scales by its peak"
            continue
        rated.append(ChannelRating(ref.code, cmp_.code, cmp_.name, ref.unit, float(grid[0]), float(grid[-1]),
                                   int(grid.size), shift, factor, iso18571(r, c, grid), grid, r, c))
    only_run = [s.code for k, s in runs.items() if k not in tests]
    only_test = [s.code for k, s in tests.items() if k not in runs]
    return Comparison(run, test, align, threshold, rated, only_run, only_test, not_rated, package_version())


def to_json(c: Comparison) -> dict[str, Any]:
    """rating.json's content."""
    return {"run": {"path": c.run.path, "test_number": c.run.label},
            "test": {"path": c.test.path, "test_number": c.test.label},
            "reference": "the test (ISO/TS 18571: the test's signal is the reference, the model's the comparison)",
            "rating": f"ISO/TS 18571 with its default parameters, by {c.package}; unrounded",
            "alignment": {"rule": c.align, "threshold": c.threshold if c.align == "first-contact" else None,
                          "description": ALIGN_TEXT[c.align]},
            "grid": f"where both channels have samples: their own where both are at {RATING_DT:g} s (10 kHz) and "
                    "offset by whole samples, else linear interpolation onto a 10 kHz grid",
            "channels": [{"code": r.code, "run_code": r.run_code, "name": r.name, "unit": r.unit,
                          "t_start_s": r.t_start_s, "t_end_s": r.t_end_s, "samples": r.samples,
                          "run_shift_s": r.shift_s, "run_unit_factor": r.unit_factor, **r.scores} for r in c.rated],
            "only_in_run": c.only_in_run, "only_in_test": c.only_in_test, "not_rated": c.not_rated}


#: What each alignment rule does, for rating.json.
ALIGN_TEXT = {"zero": "both at their own t = 0 (the ISO-MME 'Time of first sample' axis); no shift",
              "first-contact": "the run's channel shifted so that its first crossing of threshold x its peak |value| "
                               "falls on the test's (per channel)"}


def table(c: Comparison) -> str:
    """The ratings as a text table (3 decimals), then the channels not rated and those of one side only."""
    lines = [f"{'channel':16s}  {'unit':6s} {'window [ms]':>15s} " + " ".join(f"{s:>9s}" for s in SCORES)]
    for r in c.rated:
        lines.append(f"{r.code:16s}  {r.unit:6s} {1e3 * r.t_start_s:7.1f}..{1e3 * r.t_end_s:<7.1f} "
                     + " ".join(f"{r.scores[s]:9.3f}" for s in SCORES))
    for code, why in c.not_rated.items():
        lines.append(f"{code:16s}  not rated: {why}")
    if c.only_in_test:
        lines.append(f"only in the test ({len(c.only_in_test)}): {', '.join(c.only_in_test)}")
    if c.only_in_run:
        lines.append(f"only in the run ({len(c.only_in_run)}): {', '.join(c.only_in_run)}")
    return "\n".join(lines) + "\n"


def plot(path: Path, c: Comparison) -> None:
    """compare_test.png: each rated channel's test and run curves over the window, its overall rating in the title."""
    from matplotlib.figure import Figure

    n = max(len(c.rated), 1)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(5.2 * cols, 3.2 * rows))
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax, r in zip(axes, c.rated):
        ax.plot(r.t * 1e3, r.reference, color="k", label=f"test {c.test.label}")
        ax.plot(r.t * 1e3, r.comparison, color="C3", ls="--", label=f"run {c.run.label}")
        ax.set_title(f"{r.code} {r.name[:28]}\nISO/TS 18571 {r.scores['overall']:.3f} (C {r.scores['corridor']:.2f} "
                     f"P {r.scores['phase']:.2f} M {r.scores['magnitude']:.2f} S {r.scores['slope']:.2f})",
                     fontsize=8)
        ax.set_xlabel("time [ms]" + (f", run shifted {1e3 * r.shift_s:+.2f} ms" if r.shift_s else ""), fontsize=8)
        ax.set_ylabel(f"[{r.unit}] (SAE J211 sign)", fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axes[len(c.rated):]:
        ax.set_axis_off()
    if not c.rated:
        axes[0].text(0.5, 0.5, "no channel rated", ha="center", va="center")
    fig.suptitle(f"kth compare-test: run {c.run.label} against test {c.test.label} (align {c.align})", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def check_out(out: str | Path, field_name: str = "--out") -> Path:
    """The folder the rating will be written into, checked first: writable, and not a kth run folder (it would mix)."""
    from kth import paths
    from kth.results import run_folder

    d = paths.output_dir(out, field_name)
    kind = run_folder.kind_of(d) if d.is_dir() else None
    if kind is not None:
        raise ConfigError(f"{field_name}: {d} is a {run_folder.COMMANDS[kind]} folder; name another folder for the "
                          "rating")
    return d


def write_outputs(out: str | Path, c: Comparison, field_name: str = "--out") -> list[Path]:
    """Write rating.csv, rating.json and compare_test.png into ``out`` (check_out)."""
    from kth.results.tables import write_rows

    d = check_out(out, field_name)
    d.mkdir(parents=True, exist_ok=True)
    header = ["code", "run_code", "unit", "t_start_s", "t_end_s", "samples", "run_shift_s", *SCORES]
    write_rows(d / "rating.csv", header, ([r.code, r.run_code, r.unit, repr(r.t_start_s), repr(r.t_end_s), r.samples,
                                           repr(r.shift_s), *(repr(r.scores[s]) for s in SCORES)] for r in c.rated))
    (d / "rating.json").write_text(json.dumps(to_json(c), indent=1, allow_nan=False) + "\n", encoding="utf-8")
    plot(d / "compare_test.png", c)
    return [d / f for f in FILES]
