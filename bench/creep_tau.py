"""How much of a long run's energy creep is its reduced volume drifting along the branch?

The area constraint holds the area; nothing holds the volume but the transport, so τ drifts,
and the equilibrium energy moves with it along the axisymmetric branch, by de/dτ of the branch
(about −2.6 on the oblate branch at τ = 0.647). For a ``--live`` table of
``bench/long_runs.py`` this prints, from the record of least total energy on: t, the reduced
energy e, τ (regularised), e − e_least, and the branch's e(τ) − e(τ_least)
(:func:`vesiflow.model.reference.branch_energy`), and the fraction of the change of e that the
τ drift explains. ``--every-step K`` keeps only the records at multiples of K steps (the records
right after a redistancing, for a run redistanced every K steps). Usage::

    python bench/creep_tau.py runs_out/paper64_r100.tsv --branch oblate --every-step 100
"""

from __future__ import annotations

import argparse

import numpy as np
import pandas as pd

from vesiflow.model import reference


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tsv")
    ap.add_argument("--branch", default="oblate", choices=("oblate", "prolate", "stomatocyte"))
    ap.add_argument("--every-step", type=int, default=0)
    ap.add_argument("--rows", type=int, default=8)
    a = ap.parse_args(argv)
    df = pd.read_csv(a.tsv, sep="\t")
    df = df[df.time > 0]
    if a.every_step:
        df = df[df.step % a.every_step == 0]
    k = int(np.argmin(df.total_energy.to_numpy()))
    df = df.iloc[k:]
    tau, e = df.reduced_volume.to_numpy(), df.energy.to_numpy()
    ref = np.array([float(reference.branch_energy(a.branch, t)) for t in tau])
    print(f"{a.tsv}: from the least total energy (t = {df.time.iloc[0]:.3f}), {a.branch} branch, "
          f"{len(df)} records{f' at multiples of {a.every_step} steps' if a.every_step else ''}")
    print("| t | E (total) | E − E_least, relative | e | tau | e − e_least | branch e(tau) − e(tau_least) | explained |")
    print("|---|---|---|---|---|---|---|---|")
    for i in np.unique(np.linspace(0, len(df) - 1, a.rows).astype(int)):
        de, dref = e[i] - e[0], ref[i] - ref[0]
        print(f"| {df.time.iloc[i]:.2f} | {df.total_energy.iloc[i]:.4f} | "
              f"{df.total_energy.iloc[i] / df.total_energy.iloc[0] - 1:+.2e} | {e[i]:.5f} | {tau[i]:.5f} | "
              f"{de:+.2e} | {dref:+.2e} | {dref / de if de else float('nan'):.2f} |")


if __name__ == "__main__":
    main()
