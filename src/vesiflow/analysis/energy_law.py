"""The energy law of a finished run: does its total energy fall, record by record, after the transient?

A relaxation at rest-free boundaries dissipates: the total energy (bending + stretching + area
constraint + kinetic, ``total_energy`` of a run file) never increases. Issue 17's target 4 asks
that, after the first transient, it be non-increasing within :data:`RISE_TOL` relative per
record. This module checks that on any run dataset (``run.nc`` or anything with the same
``time``, ``total_energy`` and ``max_velocity`` variables); it reads arrays only.

**The transient** is the start-up: from rest, the shape's excess energy sets the fluid in
motion within a few steps, and the energy falls fastest there (by 2–30 % in the first record
of the default sweep). It is over at the first peak of ``max_velocity``: the first record
whose successor has a smaller ``max_velocity``. From there the run is a decaying relaxation,
and a velocity that grows again later (a growing mode) is inside the checked records, not
excused as transient. ``fraction=f`` instead ends it at the first record where
``max_velocity`` has fallen to f times its largest value so far (f = 1/2 is the earlier
half-peak rule; docs/validation.md, "The check: vesiflow.analysis.energy_law"); a run that
never falls that far, or whose velocity never peaks, has no checked records: ``checked`` = 0 and ``max_rise`` NaN, which
:meth:`EnergyLaw.holds` reports as not holding.

The rise of record i (i > the transient's end) is (E_i − E_{i−1}) / |E_{i−1}|; ``max_rise`` is
the largest of them (negative when every record falls), ``rises`` the number above zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["EnergyLaw", "RISE_TOL", "energy_law", "transient_end"]

#: issue 17, target 4: the largest allowed rise of the total energy per record after the
#: transient, relative to the record before
RISE_TOL = 1.0e-4


@dataclass(frozen=True)
class EnergyLaw:
    """The energy law of one run after its transient (:func:`energy_law`)."""

    #: index of the first record after the transient (``len(time)`` when it never ends)
    start: int
    #: its time (NaN when the transient never ends)
    start_time: float
    #: records checked: those after ``start`` (each against the record before)
    checked: int
    #: records whose total energy is above the record before's
    rises: int
    #: the largest relative rise per record, (E_i − E_{i−1})/|E_{i−1}| (NaN when none is checked)
    max_rise: float
    #: time of the record with the largest rise (NaN when none is checked)
    max_rise_time: float

    def holds(self, tol: float = RISE_TOL) -> bool:
        """Whether at least one record was checked and none rose by more than ``tol``."""
        return self.checked > 0 and bool(self.max_rise <= tol)


def _series(ds, name: str) -> np.ndarray:
    try:
        values = ds[name]
    except KeyError:
        raise KeyError(f"energy_law needs the variable {name!r} in the run dataset") from None
    a = np.asarray(values, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"energy_law: {name!r} must be one value per record (1-D), got the shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"energy_law: {name!r} has non-finite values (at records "
                         f"{np.flatnonzero(~np.isfinite(a))[:5].tolist()}); a run that blew up has no energy law")
    return a


def transient_end(max_velocity, fraction: float | None = None) -> int:
    """Index of the record that ends the transient (module docstring): the first peak of
    ``max_velocity`` (``fraction=None``), or the first record at or below ``fraction`` times the
    largest ``max_velocity`` so far; ``len(max_velocity)`` when there is none."""
    u = np.asarray(max_velocity, dtype=float)
    if fraction is None:
        falls = np.flatnonzero((u[1:] < u[:-1]) & (u[:-1] > 0.0))
        return int(falls[0]) if falls.size else u.size
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"transient_end: fraction must lie in (0, 1), got {fraction!r}")
    peak = np.maximum.accumulate(u) if u.size else u
    below = np.flatnonzero((peak > 0.0) & (u <= fraction * peak))
    return int(below[0]) if below.size else u.size


def energy_law(ds, fraction: float | None = None) -> EnergyLaw:
    """The energy law of a run after its transient (module docstring; ``fraction`` as in
    :func:`transient_end`).

    ``ds``: a run dataset, or any mapping of ``time``, ``total_energy`` and ``max_velocity`` to
    1-D arrays of one length (values per record, in time order).
    """
    t, e, u = (_series(ds, name) for name in ("time", "total_energy", "max_velocity"))
    if not t.size == e.size == u.size:
        raise ValueError(f"energy_law: time, total_energy and max_velocity must have one length, got "
                         f"{t.size}, {e.size}, {u.size}")
    if np.any(np.diff(t) <= 0):
        raise ValueError("energy_law: time must increase from record to record")
    start = transient_end(u, fraction)
    if start >= t.size - 1:
        return EnergyLaw(start, float(t[start]) if start < t.size else float("nan"), 0, 0, float("nan"),
                         float("nan"))
    if np.any(e[start:-1] == 0.0):
        raise ValueError("energy_law: total_energy is zero at a checked record: its relative rise is undefined")
    rise = np.diff(e[start:]) / np.abs(e[start:-1])
    i = int(np.argmax(rise))
    return EnergyLaw(start, float(t[start]), int(rise.size), int(np.sum(rise > 0.0)), float(rise[i]),
                     float(t[start + 1 + i]))
