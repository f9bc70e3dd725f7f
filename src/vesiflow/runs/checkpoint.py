"""Checkpoints: the full state of a run, written atomically, matched to its inputs on resume.

A checkpoint holds φ, the face velocities, p, r0, t, the step number, the diagnostics and
snapshots recorded so far, and a *fingerprint* of what the run depends on: the initial level
set, the grid and every parameter except those that only say how far to go (``t_end``,
``max_steps``, ``equilibrium_tol``), so that a finished run can be extended. A checkpoint whose
fingerprint differs is refused with a message, never silently reused.

Files are numpy ``.npz`` archives (no pickles) written to a temporary name in the same
directory, flushed to disk and renamed, so a crash while writing leaves the previous
checkpoint intact.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import sys
import time as _time
from pathlib import Path

import numpy as np

from vesiflow.grid import Grid
from vesiflow.model.params import Params
from vesiflow.runs.io import atomic_path

__all__ = ["CheckpointMismatch", "fingerprint", "save", "load", "announce_resume", "Checkpointer"]

log = logging.getLogger(__name__)

#: parameters that do not change the solution up to where a run got: excluded from the fingerprint
_EXTENT_ONLY = ("t_end", "max_steps", "equilibrium_tol", "checkpoint_every_steps", "checkpoint_every_seconds",
                "output_interval", "diagnostics_every",
                "stationary_window", "stationary_velocity", "stationary_rate")
FORMAT_VERSION = 1
#: parameters added after checkpoints of this format were first written, with the value the
#: solver had before they existed: at that value they are left out of the fingerprint, so a
#: checkpoint of an earlier version is still resumed (tests/runs/test_checkpoint.py)
_ADDED_LATER = {"bending_form": "eq27", "weno_weights": "js", "filter_order": 0, "filter_time": 2.0e-3,
                "area_gradient": "shape", "constraint_area": "regularised",
                # the solver before had a fresh response every step (0), then reused it at 0.02
                # (the default before 0.1, issue 19); the default reuse changes a run by ~1e-4 of
                # max|u| in its first steps from rest (tests/model/test_step_speedups.py) and the
                # 64³ cases' e, τ and drift by a few 1e-7 against 0.02
                # (docs/validation.md#speed-summary), so it resumes those (at the default 0.1 the
                # key is left out, as it was at 0.02)
                "constraint_response_tol": 0.1, "redistance_every": 0, "redistance_tolerance": None,
                "redistance_spread": False, "force_balance": "cells",
                # timeacc (issue 18)
                "stabiliser_symbol": "isotropic", "stabiliser_margin": 0.25, "time_accuracy": None,
                "semi_implicit": False, "semi_implicit_bending": 1.0,
                "semi_implicit_stretching": 0.0,
                # the elastic force's r0 term (issue 17; docs/validation.md#redistancing-summary):
                # off, the force of before
                "elastic_r0_transport": False}
#: parameters that play no part unless another one is set (name → (that parameter, its off
#: value)): left out of the fingerprint while it is off
_ONLY_WITH = {"constraint_area": ("area_constraint", 0.0)}


class CheckpointMismatch(ValueError):
    """The checkpoint was written for other inputs or parameters."""


def fingerprint(phi0: np.ndarray, grid: Grid, params: Params) -> str:
    """SHA-256 of the initial level set, the grid and the parameters that change the solution."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(phi0, dtype=np.float64).tobytes())
    h.update(json.dumps({k: np.asarray(v).tolist() for k, v in grid.to_attrs().items()}, sort_keys=True).encode())
    d = params.to_dict()
    p = {k: v for k, v in d.items()
         if k not in _EXTENT_ONLY and not (k in _ADDED_LATER and v == _ADDED_LATER[k])
         and not (k in _ONLY_WITH and d[_ONLY_WITH[k][0]] == _ONLY_WITH[k][1])}
    h.update(json.dumps(p, sort_keys=True).encode())
    return h.hexdigest()


def save(path: str | os.PathLike, state, fp: str, diagnostics: dict | None = None,
         snapshots: dict | None = None) -> Path:
    """Write the checkpoint atomically. ``diagnostics``/``snapshots``: name → array."""
    path = Path(path)
    arrays = {
        "format_version": np.int64(FORMAT_VERSION),
        "fingerprint": np.asarray(fp),
        "phi": state.phi, "ux": state.u[0], "uy": state.u[1], "uz": state.u[2], "p": state.p,
        "t": np.float64(state.t), "step": np.int64(state.step),
        "has_r0": np.bool_(state.r0 is not None),
    }
    if state.r0 is not None:
        arrays["r0"] = state.r0
    for name, value in state.extras.items():       # what the stepper keeps (redistancing count, pending increments)
        arrays["extra__" + name] = np.asarray(value)
    for prefix, group in (("diag__", diagnostics or {}), ("snap__", snapshots or {})):
        for name, value in group.items():
            arrays[prefix + name] = np.asarray(value)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
    return path


def load(path: str | os.PathLike, fp: str | None = None):
    """``(state, diagnostics, snapshots)`` from a checkpoint; ``fp`` must match when given."""
    from vesiflow.model.stepping import State

    with np.load(path, allow_pickle=False) as z:
        if int(z["format_version"]) != FORMAT_VERSION:
            raise CheckpointMismatch(f"checkpoint {path} has format {int(z['format_version'])}, "
                                     f"this vesiflow reads {FORMAT_VERSION}")
        if fp is not None and str(z["fingerprint"]) != fp:
            raise CheckpointMismatch(
                f"checkpoint {path} was written for other inputs or parameters (fingerprint "
                f"{str(z['fingerprint'])[:12]}…, this run {fp[:12]}…); delete it or restore the original "
                f"inputs to resume")
        state = State(phi=z["phi"].copy(), u=(z["ux"].copy(), z["uy"].copy(), z["uz"].copy()), p=z["p"].copy(),
                      t=float(z["t"]), step=int(z["step"]), r0=z["r0"].copy() if bool(z["has_r0"]) else None,
                      extras={k[7:]: z[k].item() if z[k].ndim == 0 else z[k].copy()
                              for k in z.files if k.startswith("extra__")})
        diagnostics = {k[6:]: z[k].copy() for k in z.files if k.startswith("diag__")}
        snapshots = {k[6:]: z[k].copy() for k in z.files if k.startswith("snap__")}
    return state, diagnostics, snapshots


def announce_resume(path, state, t_end: float | None = None) -> str:
    """Say on stderr and in the log (INFO) that a run goes on from the checkpoint ``path`` at
    ``state``'s step and time, so that a resumed run never passes for a fresh one."""
    message = (f"resuming from checkpoint {path}: step {state.step}, t = {state.t:.6g}"
               + (f" of t_end = {t_end:.6g}" if t_end is not None else ""))
    log.info(message)
    print(f"vesiflow: {message}", file=sys.stderr, flush=True)
    return message


class Checkpointer:
    """Observer of :func:`vesiflow.runs.simulate.simulate` that checkpoints every ``every_steps``
    steps or ``every_seconds`` of wall time, whichever comes first, and on request
    (:meth:`write_now`, used by the signal handler).

    ``collect`` is a callable returning ``(diagnostics, snapshots)`` dicts of arrays of what the
    run has recorded so far.
    """

    def __init__(self, path, fp: str, every_steps: int | None = None, every_seconds: float | None = 300.0,
                 collect=None):
        self.path = Path(path)
        self.fp = fp
        self.every_steps = every_steps
        self.every_seconds = every_seconds
        self.collect = collect or (lambda: ({}, {}))
        self._last_wall = _time.monotonic()
        self.written = 0
        self._state = None

    def start(self, stepper, state):
        self._last_wall = _time.monotonic()
        self._state = state

    def observe(self, stepper, state, dt):
        self._state = state
        due = self.every_steps is not None and state.step % self.every_steps == 0
        due = due or (self.every_seconds is not None and _time.monotonic() - self._last_wall >= self.every_seconds)
        if due:
            self.write_now()

    def finish(self, stepper, state):
        self._state = state

    def write_now(self):
        if self._state is None:
            return
        diagnostics, snapshots = self.collect()
        save(self.path, self._state, self.fp, diagnostics, snapshots)
        self._last_wall = _time.monotonic()
        self.written += 1
        log.info("checkpoint at step %d, t = %.6g -> %s", self._state.step, self._state.t, self.path)
