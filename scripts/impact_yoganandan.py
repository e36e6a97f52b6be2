"""The Yoganandan et al. 2001 knee impacts in kth: 23.4 kg at 4.3, 6.0 and 7.6 m/s, side by side with the series.

Runs ``kth impact`` at the three speeds (default pad, passive muscles, flex shells) with each knee contact (``tissue``,
the default: the knee's soft tissue in series with the pad; ``box``: the bone on the face), prints each run's peak
force, time to peak, loading rate and impulse (CFC 600; definitions in kth.results.impact_outputs), the pad's and the
tissue's largest compression, against the ranges of Yoganandan, Pintar, Gennarelli, Maltese et al. 2001 (Stapp Car
Crash Journal 45, SAE 2001-22-0020), and draws the force-time plot docs/impact_yoganandan.png. About 20 s on one core.

    python scripts/impact_yoganandan.py [--pad NAME] [--knee-contact both|tissue|box] [--no-seat-back]
        [--out docs/impact_yoganandan.png]
"""

from __future__ import annotations

import argparse

from kth import api, paths
from kth.results import impact_outputs
from kth.scenarios import impact

SPEEDS = (4.3, 6.0, 7.6)

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pad", default=impact.ImpactConfig.pad)
    ap.add_argument("--knee-contact", default="both", help="both | tissue | box")
    ap.add_argument("--no-seat-back", action="store_true", help="no seat back: the seat pan only")
    ap.add_argument("--out", default="docs/impact_yoganandan.png")
    args = ap.parse_args()
    contacts = ("tissue", "box") if args.knee_contact == "both" else (args.knee_contact,)
    configs = [impact.ImpactConfig(mass=23.4, speed=v, pad=args.pad, knee_contact=k, seat_back=not args.no_seat_back)
               for k in contacts for v in SPEEDS]  # all validated first
    out = paths.output_file(args.out, "--out")
    pub = impact_outputs.published_ranges()
    runs = {}
    print("contact  speed  peak_N  time_to_peak_ms  loading_rate_N_per_ms  impulse_Ns  contact_ms  femur_mid_N  hip_N  "
          "pad_crush_mm  pad_densified  tissue_mm  tissue_to_bone")
    for c in configs:
        r = api.run_impact(c)
        s = r.summary
        runs[f"{c.knee_contact} {c.speed:g} m/s"] = (r.run.t, r.channels)
        print(f"{c.knee_contact:7s}  {c.speed:5.1f}  {s['peak_force_N']:6.0f}  {1e3 * s['time_to_peak_s']:15.2f}  "
              f"{s['loading_rate_N_per_ms']:21.0f}  {s['impulse_Ns']:10.1f}  {1e3 * s['contact_duration_s']:10.1f}  "
              f"{s['femur_peak_axial_N'][c.side + '_mid']:11.0f}  {s['hip_peak_N'][c.side]:5.0f}  "
              f"{1e3 * s['max_pad_crush_m']:12.1f}  {s['pad_densified']!s:13s}  "
              f"{1e3 * s['max_tissue_compression_m']:9.2f}  {s['tissue_bone_contact']}")
    print(f"published (4.3-7.6 m/s, {pub['source']}): peak {pub['peak_force_range_N']} N, loading rate "
          f"{pub['loading_rate_range_N_per_ms']} N/ms, impulse {pub['impulse_range_Ns']} N s")
    # a colour per speed, a line style per knee contact
    styles = {f"{c.knee_contact} {c.speed:g} m/s": (f"C{SPEEDS.index(c.speed)}", "-" if c.knee_contact == "tissue"
                                                    else "--") for c in configs}
    seat = ", no seat back" if args.no_seat_back else ""
    impact_outputs.plot_force(out, runs, side=configs[0].side, femur=False, styles=styles,
                              title=f"kth impact, 23.4 kg, pad {args.pad}{seat}: Yoganandan et al. 2001 speeds "
                                    "(impactor load cell)")
    print(f"wrote {out}")
