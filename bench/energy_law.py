"""Issue 17, target 4 over a sweep: the energy law of every case's run after its transient.

Reads ``RESULTS/cases/*/run.nc`` of a finished workflow run (``snakemake ... --directory D``:
``RESULTS`` = ``D/results``) and prints one table row per case from
:func:`vesiflow.analysis.energy_law.energy_law`: records, stop reason, the record that ends the
transient (the first peak of max abs(u)), the records checked, how many rose, the largest rise
per record (relative) and its time, the rise of the last record with the last two time steps
(the stationarity stop and the time cap shorten the last step), whether target 4
(≤ ``RISE_TOL`` = 1e-4) holds, and the same check under session 8's definition of the transient
(max abs(u) at half its peak). Usage: ``python bench/energy_law.py results``.
"""

from __future__ import annotations

import argparse
import glob
import os

import xarray as xr

from vesiflow.analysis.energy_law import RISE_TOL, energy_law


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", help="the workflow's results/ folder (with cases/*/run.nc)")
    a = ap.parse_args(argv)
    paths = sorted(glob.glob(os.path.join(a.results, "cases", "*", "run.nc")))
    if not paths:
        raise SystemExit(f"no cases/*/run.nc under {a.results}")
    print("| case | records | stop | transient ends: record (t) | checked | rises | largest rise (t) | "
          "rise of the last record (its dt / the dt before) | holds | half the peak: checked, rises, largest |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    bad = []
    for p in paths:
        with xr.open_dataset(p) as ds:
            law, half = energy_law(ds), energy_law(ds, fraction=0.5)
            e, dt = ds.total_energy.values, ds.dt.values
            last = (e[-1] - e[-2]) / abs(e[-2])
            h = f"{half.checked}, {half.rises}, {half.max_rise:+.2e}" if half.checked else "0 (max abs(u) never halves)"
            print(f"| {ds.attrs['case']} | {e.size} | {ds.attrs['stop_reason']} | {law.start} ({law.start_time:.4f}) | "
                  f"{law.checked} | {law.rises} | {law.max_rise:+.2e} ({law.max_rise_time:.4f}) | "
                  f"{last:+.1e} ({dt[-1]:.1e} / {dt[-2]:.1e}) | {'yes' if law.holds() else '**no**'} | {h} |")
            if not law.holds():
                bad.append(ds.attrs["case"])
    print(f"\n{len(paths)} cases; breaking target 4 (a rise above {RISE_TOL:g} per record after the transient, "
          f"or no record checked): {', '.join(bad) if bad else 'none'}")


if __name__ == "__main__":
    main()
