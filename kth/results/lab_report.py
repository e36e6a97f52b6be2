"""A sled run as a crash-lab test report (PowerPoint): the protocol's femur/KTH page for the channels kth has.

pyisomme builds such reports for physical tests, but it cannot be installed beside kth (it pins numpy ~= 1.26) and
its figure pages need a headless Chrome (kaleido); kth therefore writes the femur/KTH page itself, with python-pptx,
from the run's summary.json and channels.csv, laid out as a protocol page: the CFC 600 femur force of each leg
against the protocol's limits, and the values and assessment the protocol reads from it. Pages that need channels
kth does not simulate (head, neck, chest, tibia...) are listed as left out.
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from kth.body.anatomy import SIDES
from kth.errors import ConfigError
from kth.results import occupant_criteria, plots, run_folder
from kth.results.sled_outputs import draw_protocol_panel

#: Per protocol: its title, the body regions of its full report kth does not simulate, and the femur rows shown
#: (label, summary injury key, formatter).
PROTOCOLS: dict[str, dict[str, Any]] = {
    "fmvss208": {"title": "FMVSS 208 (49 CFR 571.208, S6.5): femur", "left_out": ["head (HIC)", "neck (Nij)",
                                                                                  "chest"]},
    "euro_ncap": {"title": "Euro NCAP frontal: knee, femur and pelvis", "left_out": ["head", "neck", "chest",
                                                                                     "tibia", "foot and ankle"]},
    "un_r94": {"title": "UN Regulation No. 94 (frontal collision): femur force criterion",
               "left_out": ["head (HPC)", "neck", "chest (ThCC, VC)", "tibia (TI, TCFC)", "knee slide"]},
    "iihs": {"title": "IIHS frontal: knee-thigh-hip", "left_out": ["head and neck", "chest", "lower leg and foot"]},
}


#: Per protocol, the injury values of each leg its page reads (summary.json ``injury.<side>``), with their types.
FIELDS: dict[str, tuple[tuple[str, type], ...]] = {
    "fmvss208": (("peak_N", float), ("fmvss208_limit_N", float), ("fmvss208_pass", bool)),
    "euro_ncap": (("peak_N", float), ("euro_ncap_duration_above_higher_s", float),
                  ("euro_ncap_lower_limit.worst_level_N", float),
                  ("euro_ncap_lower_limit.cumulative_duration_s", float),
                  ("euro_ncap_lower_limit.allowed_duration_s", float), ("euro_ncap_band", str)),
    "un_r94": (("peak_N", float), ("un_r94_exceeded", bool)),
    "iihs": (("peak_N", float), ("iihs_kth_impulse_Ns", float), ("iihs_kth_rating", str)),
}
#: The channel the femur page plots, per side.
FEMUR_CHANNEL = "femur_{s}_mid_axial_cfc600_N"


def _rows(protocol: str, inj: Mapping[str, Any]) -> list[tuple[str, str]]:
    """The protocol's values of one leg, as (label, text)."""
    peak = f"{inj['peak_N'] / 1e3:.2f} kN"
    if protocol == "fmvss208":
        return [("peak femur force", peak), ("limit", f"{inj['fmvss208_limit_N']:,.0f} N"),  # exact: 6,805 N
                ("result", "pass" if inj["fmvss208_pass"] else "fail")]
    if protocol == "euro_ncap":
        ll = inj["euro_ncap_lower_limit"]
        return [("peak femur force", peak), ("time above the higher limit",
                                             f"{1e3 * inj['euro_ncap_duration_above_higher_s']:.1f} ms"),
                ("lower-limit check", f"{ll['worst_level_N'] / 1e3:.2f} kN for {1e3 * ll['cumulative_duration_s']:.1f}"
                                      f" ms (allowed {1e3 * ll['allowed_duration_s']:.1f} ms)"),
                ("band", str(inj["euro_ncap_band"]))]
    if protocol == "un_r94":
        return [("peak femur force", peak), ("femur force criterion", "exceeded" if inj["un_r94_exceeded"] else "met")]
    return [("peak femur force", peak), ("KTH impulse", f"{inj['iihs_kth_impulse_Ns']:.0f} N s"),
            ("rating", str(inj["iihs_kth_rating"]))]


def _check_fields(sp: Path, summary: Mapping[str, Any], protocol: str) -> None:
    """Refuse (one line naming the field) a summary without the values of each leg the protocol's page reads: a
    missing, null (a NaN kth wrote, with its reason) or mistyped value, or an ``injury`` that is not a table of
    sides."""
    inj = summary.get("injury")
    if not isinstance(inj, Mapping) or not all(isinstance(inj.get(s), Mapping) for s in SIDES):
        raise ConfigError(f"run_dir: {sp}: injury must be a table of the sides {', '.join(SIDES)}, got "
                          f"{json.dumps(inj)[:60]}")
    given = summary.get("null_values")
    nulls: Mapping[str, Any] = given if isinstance(given, Mapping) else {}
    for s in SIDES:
        for key, kind in FIELDS[protocol]:
            v: Any = inj[s]
            for part in key.split("."):
                v = v.get(part, KeyError) if isinstance(v, Mapping) else KeyError
            name = f"injury.{s}.{key}"
            if v is KeyError:
                raise ConfigError(f"run_dir: {sp}: {name} is missing; the {protocol} page needs it")
            if v is None:
                why = f" ({nulls[name]})" if name in nulls else ""
                raise ConfigError(f"run_dir: {sp}: {name} is null{why}; the {protocol} page needs a value")
            ok = isinstance(v, bool) if kind is bool else (
                isinstance(v, (int, float)) and not isinstance(v, bool) if kind is float else isinstance(v, kind))
            if not ok:
                raise ConfigError(f"run_dir: {sp}: {name} is {v!r}, not a {kind.__name__}")


def _read_run(run_dir: Path, protocol: str) -> tuple[dict, np.ndarray, dict[str, np.ndarray]]:
    """The summary, time and channels of a finished sled run folder (run_folder.check_run), with every value the
    protocol's page reads (``_check_fields``) and the femur channels it plots."""
    marker = run_folder.check_run(run_dir, ("sled",))
    sp, cp = run_dir / "summary.json", run_dir / "channels.csv"
    try:
        summary = json.loads(sp.read_text(encoding="utf-8"))
        data = np.genfromtxt(cp, delimiter=",", names=True)
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise ConfigError(f"run_dir: {run_dir}'s summary.json or channels.csv is damaged ({e})") from None
    if not isinstance(summary, dict) or "injury" not in summary or data.dtype.names is None:
        raise ConfigError(f"run_dir: {sp} has no injury results")
    if summary.get("run_id") != marker["run_id"]:
        raise ConfigError(f"run_dir: {sp} is run {summary.get('run_id')}'s, the folder run {marker['run_id']}'s")
    why = occupant_criteria.not_applicable(protocol, _size(summary))  # before the nulls it explains
    if why is not None:
        raise ConfigError(f"--protocol {protocol}: run_dir {run_dir}'s occupant: {why}")
    _check_fields(sp, summary, protocol)
    cols = {n: np.asarray(data[n], dtype=float) for n in data.dtype.names}
    for name in ["t_s", *(FEMUR_CHANNEL.format(s=s) for s in SIDES)]:
        if name not in cols:
            raise ConfigError(f"run_dir: {cp} has no column {name}")
    return summary, cols.pop("t_s"), cols


def _size(summary: Mapping[str, Any]) -> str:
    """The size a run's occupant is assessed as: its summary's ``criteria.size`` (summaries written before sizes:
    from its settings' occupant, kth.results.occupant_criteria.settings_size)."""
    given = summary.get("criteria")
    if isinstance(given, Mapping) and given.get("size") in occupant_criteria.SIZE_TITLES:
        return str(given["size"])
    settings = summary.get("settings")
    return occupant_criteria.settings_size(settings if isinstance(settings, Mapping) else {})


def _plot(t: np.ndarray, ch: Mapping[str, np.ndarray], protocol: str, size: str = "m50") -> bytes:
    """The femur page's figure (PNG bytes): the CFC 600 midshaft force of each leg against time, with the bands a
    peak falls in whatever its duration, and against the protocol's own variable (cumulative duration, or the IIHS
    impulse) with its limits, as pyisomme draws them (kth.results.plots)."""
    limits = plots.femur_limits(protocol, size)
    fig = Figure(figsize=(11.0, 3.8))
    ax, panel = fig.subplots(1, 2, sharey=True)
    forces = {f"femur {s} (CFC 600)": (t, np.asarray(ch[FEMUR_CHANNEL.format(s=s)])) for s in SIDES}
    colors = {}
    for name, (tt, f) in forces.items():
        (ln,) = ax.plot(tt * 1e3, f / 1e3, label=name)
        colors[name] = ln.get_color()
    lo = min(0.0, *(float(np.min(f)) for _, f in forces.values()))
    hi = max(max(max(b.force_N) for b in limits.boundaries), *(float(np.max(f)) for _, f in forces.values()))
    ylim = (lo / 1e3 - 0.04 * (hi - lo) / 1e3, hi / 1e3 + 0.12 * (hi - lo) / 1e3)
    ax.set_ylim(ylim)
    plots.draw_time_bands(ax, limits, ylim=ylim)
    draw_protocol_panel(panel, limits, forces, colors, ylim)
    ax.set_xlabel("time from pulse start [ms]")
    ax.set_ylabel("femur axial force, compression + [kN]")
    ax.set_title(f"midshaft (load cell); {limits.title}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    return buf.getvalue()


def write_report(run_dir: str | Path, protocol: str, out: str | Path) -> list[str]:
    """Write the protocol's femur/KTH report of a `kth sled` run folder to ``out`` (.pptx); returns the pages left
    out (regions kth does not simulate).

    Raises:
        ConfigError: Unknown protocol, or a folder that is not a finished run (naming the field).
    """
    from pptx import Presentation
    from pptx.util import Inches, Pt

    if protocol not in PROTOCOLS:
        raise ConfigError(f"--protocol {protocol!r} is not valid; valid: {', '.join(PROTOCOLS)}")
    summary, t, ch = _read_run(Path(run_dir), protocol)
    spec = PROTOCOLS[protocol]
    prs = Presentation()
    prs.slide_width, prs.slide_height = Inches(10), Inches(7.5)
    title = prs.slides.add_slide(prs.slide_layouts[0])
    title.shapes.title.text = spec["title"]
    st = summary.get("settings", {})
    size = _size(summary)
    who = occupant_criteria.run_label(st)  # occupant, posture, bolster and feet, on both slides
    title.placeholders[1].text = (f"kth sled run {summary.get('run_id', '?')}: preset {st.get('preset')}, "
                                  f"activation {st.get('activation')}, MuJoCo {st.get('mujoco')}\n{who}\n"
                                  f"limits of the {occupant_criteria.SIZE_TITLES[size]}")
    page = prs.slides.add_slide(prs.slide_layouts[5])
    page.shapes.title.text = f"{spec['title']}: results"
    line = page.shapes.title.text_frame.add_paragraph()  # under the title, in small print
    line.text = f"{who}; limits of the {occupant_criteria.SIZE_TITLES[size]}"
    line.font.size = Pt(11)
    page.shapes.add_picture(io.BytesIO(_plot(t, ch, protocol, size)), Inches(0.5), Inches(1.3), width=Inches(9))
    rows = {s: _rows(protocol, summary["injury"][s]) for s in SIDES}
    n = len(rows[SIDES[0]])
    table = page.shapes.add_table(n + 1, 3, Inches(0.5), Inches(5.5), Inches(9), Inches(0.3 * (n + 1))).table
    for j, head in enumerate(["", "left", "right"]):
        table.cell(0, j).text = head
    for i in range(n):
        table.cell(i + 1, 0).text = rows["l"][i][0]
        table.cell(i + 1, 1).text = rows["l"][i][1]
        table.cell(i + 1, 2).text = rows["r"][i][1]
        for j in range(3):
            for p in table.cell(i + 1, j).text_frame.paragraphs:
                p.font.size = Pt(11)
    notes = prs.slides.add_slide(prs.slide_layouts[1])
    notes.shapes.title.text = "Pages left out"
    notes.placeholders[1].text = ("kth simulates the knee-thigh-hip only; these pages of the protocol need channels "
                                  "it does not have: " + "; ".join(spec["left_out"]))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    prs.save(str(out))
    return list(spec["left_out"])
