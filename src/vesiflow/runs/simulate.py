"""The run loop: ``simulate(phi0, grid, params)`` → an xarray Dataset of the relaxation.

The loop advances a :class:`~vesiflow.model.stepping.State` with a
:class:`~vesiflow.model.stepping.Stepper` and hands the state to small observer objects — the
diagnostics recorder, the snapshot recorder, the progress logger, a checkpointer — which
decide for themselves when to act; nothing is written inline.

Stopping: at ``t_end``, after ``max_steps``, or, when ``equilibrium_tol`` is set, once the
relative rate of change of the total energy over the last diagnostics interval,
``|ΔE| / (E Δt)``, falls below it; when ``stationary_window`` is set, once the shape is
stationary over that window (max|u|, e and τ: :meth:`DiagnosticsRecorder.stationary`,
``stop_reason`` "stationary"; ``t_end`` is then the time cap); and when the membrane pinches (its thinnest part or a gap
below ``pinch_cells`` cells) or changes topology (:meth:`DiagnosticsRecorder.topology_stop`):
the run then ends normally with the message in ``stop_reason`` ("pinch at step …" or
"topology change at step …") and a warning in the log. A non-finite field or a velocity above
``BLOWUP_VELOCITY`` stops the run with :class:`SimulationError` naming the step, the time
and the offending diagnostic; so does a floating-point overflow or invalid operation inside a
step (the step runs under ``np.errstate(over/invalid/divide="raise")``, whatever the caller's
settings; underflow is left to the caller's setting).
"""

from __future__ import annotations

import logging
import math
import os
import signal
import sys
import time as _time
from pathlib import Path
from typing import Sequence

import numpy as np
import xarray as xr

from vesiflow.grid import Grid
from vesiflow.model import stepping
from vesiflow.model.params import Params
from vesiflow.model.stepping import State, Stepper
from vesiflow.numerics import integrals
from vesiflow.runs import diagnostics
from vesiflow.runs.io import grid_dataset, provenance

__all__ = ["BLOWUP_VELOCITY", "SimulationError", "SimulationInterrupted", "Observer", "DiagnosticsRecorder", "SnapshotRecorder",
           "ProgressLogger", "simulate", "run_dataset"]

log = logging.getLogger(__name__)

#: A face velocity above this (in the units of the dimensionless model) is a blow-up.
BLOWUP_VELOCITY = 1e4


class SimulationError(RuntimeError):
    """The run became non-finite or blew up; the message names the step, time and diagnostic."""


class SimulationInterrupted(RuntimeError):
    """SIGTERM or SIGINT arrived: a checkpoint was written (when configured) and the run stopped."""


class Observer:
    """Something that watches the run: ``start`` once, ``observe`` after every step, ``finish`` once."""

    def start(self, stepper: Stepper, state: State) -> None:  # pragma: no cover - default no-op
        pass

    def observe(self, stepper: Stepper, state: State, dt: float) -> None:  # pragma: no cover
        pass

    def finish(self, stepper: Stepper, state: State) -> None:  # pragma: no cover
        pass


class DiagnosticsRecorder(Observer):
    """Records :data:`vesiflow.runs.diagnostics.VARIABLES` every ``every`` steps (and at t = 0 and the end);
    the thickness and the gap on the first, every :data:`~vesiflow.runs.diagnostics.THICKNESS_EVERY`-th
    and the last row, and on every row where they could be within
    :data:`~vesiflow.runs.diagnostics.THICKNESS_WATCH` cells of ``pinch_cells`` (NaN on the others):
    the last measured value less twice :func:`~vesiflow.runs.diagnostics.travel_cells` since
    (the two sides of a sheet or a neck approaching each other at the fluid's largest speed) and
    twice the zero set's shift at each redistancing since (``redistance_shift``). So a skipped row
    is one where the run could not have stopped at a pinch; the watch, 4 cells, is far above the
    measurement's own error (a fraction of a cell)."""

    def __init__(self, every: int, live_path=None, pinch_cells: float = 0.0):
        self.every = int(every)
        self.pinch_cells = float(pinch_cells)
        self.times: list[float] = []
        self.rows: list[dict] = []
        self.reference: dict | None = None
        self.live_path = live_path
        self._steps_speed = 0.0   # the largest max |u| of the steps since the last record

    def _write_live(self, row: dict, rewrite: bool = False) -> None:
        """Append the row to the tab-separated live file, flushed and synced, so that a long
        run can be watched (``pandas.read_csv(path, sep="\t")``) at any moment (``rewrite``:
        write the whole file again, the last row having changed)."""
        if self.live_path is None:
            return
        names = list(diagnostics.VARIABLES)
        new = rewrite or not os.path.exists(self.live_path) or not self.rows[:-1]
        with open(self.live_path, "w" if new else "a") as fh:
            if new:
                fh.write("time\t" + "\t".join(names) + "\n")
                for t, r in zip(self.times[:-1], self.rows[:-1]):
                    fh.write(f"{t!r}\t" + "\t".join(repr(r[n]) for n in names) + "\n")
            fh.write(f"{self.times[-1]!r}\t" + "\t".join(repr(row[n]) for n in names) + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def export(self) -> dict:
        """What a checkpoint needs to restore this recorder (name → array)."""
        out = {"time": np.asarray(self.times)}
        for name in diagnostics.VARIABLES:
            out[name] = np.asarray([r[name] for r in self.rows])
        if self.reference is not None:
            for key, value in self.reference.items():
                out[f"reference_{key}"] = np.float64(value)
        out["steps_speed"] = np.float64(self._steps_speed)   # the open window of max_velocity_steps
        return out

    def restore(self, data: dict) -> None:
        self.times = [float(t) for t in data["time"]]
        # a checkpoint written before a diagnostic existed restores it as NaN for its rows
        nan = np.full(len(self.times), np.nan)
        cols = {n: np.asarray(data[n]) if n in data else nan for n in diagnostics.VARIABLES}
        self.rows = [{n: c[i].item() for n, c in cols.items()} for i in range(len(self.times))]
        ref = {k: float(data[f"reference_{k}"]) for k in diagnostics.DRIFT_REFERENCE if f"reference_{k}" in data}
        self.reference = ref or None
        self._steps_speed = float(data["steps_speed"]) if "steps_speed" in data else 0.0

    def _record(self, stepper, state, dt, last=False):
        if self.times and state.t == self.times[-1]:
            if last and math.isnan(self.rows[-1]["min_thickness_cells"]):
                # the last row was recorded without the thickness: add it
                self.rows[-1].update(diagnostics.thickness_and_gap(stepper, state))
                self._write_live(self.rows[-1], rewrite=True)
            return
        row = diagnostics.measure(stepper, state, dt, self.reference, thickness=False)
        row["max_velocity_steps"] = max(self._steps_speed, row["max_velocity"])
        self._steps_speed = 0.0
        if (last or len(self.rows) % diagnostics.THICKNESS_EVERY == 0
                or self._near_pinch(row, state.t, stepper.grid.dx)):
            row.update(diagnostics.thickness_and_gap(stepper, state))
        if self.reference is None or len(self.reference) < len(diagnostics.DRIFT_REFERENCE):
            # the first row's values (those an older checkpoint lacks, from the first row after it)
            self.reference = {**{k: row[k] for k in diagnostics.DRIFT_REFERENCE}, **(self.reference or {})}
        for name in ("energy", "max_velocity", "total_energy"):
            if not math.isfinite(row[name]):
                raise SimulationError(f"non-finite {name} at step {state.step}, t = {state.t:.6g}")
        self.times.append(state.t)
        self.rows.append(row)
        self._write_live(row)

    def _near_pinch(self, row: dict, t_now: float, dx: float) -> bool:
        """The thickness or the gap, by its last measurement and the distance the membrane can
        have moved since (``row``, at ``t_now``, the row about to be recorded; ``dx`` the grid
        spacing), could be within THICKNESS_WATCH cells of pinch_cells: the fluid's travel (both
        sides approaching) and the zero set's shift at each redistancing since."""
        bound = self.pinch_cells + diagnostics.THICKNESS_WATCH
        k = next((i for i in range(len(self.rows) - 1, -1, -1)
                  if not math.isnan(self.rows[i]["min_thickness_cells"])), None)
        if k is None:
            return True
        rows = self.rows[k:] + [row]
        moved = 2.0 * diagnostics.travel_cells(self.times[k:] + [t_now], [r["max_velocity_steps"] for r in rows], dx)
        moved += 2.0 * sum(max(b["redistance_count"] - a["redistance_count"], 0) * b["redistance_shift"]
                           for a, b in zip(rows[:-1], rows[1:]))
        if not math.isfinite(moved):   # (rows restored from a checkpoint without the speeds)
            return True
        return any(self.rows[k][name] - moved < bound for name in ("min_thickness_cells", "min_gap_cells"))

    def start(self, stepper, state):
        if not self.rows:  # (a recorder restored from a checkpoint goes on where it was)
            self._record(stepper, state, 0.0)

    def observe(self, stepper, state, dt):
        self._last_dt = dt
        if stepper.last_speed is not None and stepper.last_speed > self._steps_speed:
            self._steps_speed = stepper.last_speed
        if state.step % self.every == 0:
            self._record(stepper, state, dt)

    def finish(self, stepper, state):
        self._record(stepper, state, getattr(self, "_last_dt", 0.0), last=True)

    def relative_energy_rate(self) -> float:
        """|ΔE_total| / (E_total Δt) over the last recorded interval (inf before two records)."""
        if len(self.rows) < 2:
            return math.inf
        e0, e1 = self.rows[-2]["total_energy"], self.rows[-1]["total_energy"]
        dt = self.times[-1] - self.times[-2]
        return abs(e1 - e0) / (abs(e1) * dt) if dt > 0 and e1 != 0 else math.inf

    def stationary(self, window: float, velocity: float, rate: float) -> bool:
        """True when the records of the last ``window`` of time (at least 3, the oldest at least
        ``window`` before the last) all have max|u| < ``velocity`` and e and τ vary over them by
        less than ``rate`` per unit time (e relative to its last value; τ the marching-cubes one
        where finite, else the regularised one)."""
        if len(self.times) < 3 or self.times[-1] - self.times[0] < window:
            return False
        t_last = self.times[-1]
        k = len(self.times) - 1
        while k > 0 and self.times[k] > t_last - window:
            k -= 1
        rows = self.rows[k:]
        if len(rows) < 3:
            return False
        if max(r["max_velocity"] for r in rows) >= velocity:
            return False
        e = [r["energy"] for r in rows]
        tau = [r["reduced_volume_mesh"] if math.isfinite(r["reduced_volume_mesh"]) else r["reduced_volume"]
               for r in rows]
        span = t_last - self.times[k]
        return (max(e) - min(e)) / (abs(e[-1]) * span) < rate and (max(tau) - min(tau)) / span < rate

    def topology_stop(self, pinch_cells: float) -> str:
        """Why the membrane can no longer be trusted, from the last record ("" if it can): the
        Euler characteristic of the enclosed region changed since t = 0, or the thinnest
        part or the narrowest gap is below ``pinch_cells`` cells."""
        if not self.rows:
            return ""
        first, last, t = self.rows[0], self.rows[-1], self.times[-1]
        where = f"at step {last['step']}, t = {t:.6g}"
        if last["euler_characteristic"] != first["euler_characteristic"]:
            return (f"topology change {where}: the Euler characteristic of the vesicle went from "
                    f"{first['euler_characteristic']} to {last['euler_characteristic']} (punched through, "
                    f"pinched off or fused); thinnest part {last['min_thickness_cells']:.2f} cells")
        for name, what in (("min_thickness_cells", "thinnest part of the vesicle"),
                           ("min_gap_cells", "narrowest gap between two sheets of the membrane")):
            if last[name] < pinch_cells:
                return (f"pinch {where}: the {what} is {last[name]:.2f} cells, below pinch_cells = "
                        f"{pinch_cells:g}; refine the grid to follow it")
        return ""

    def dataset(self) -> xr.Dataset:
        ds = xr.Dataset(coords={"time": ("time", np.asarray(self.times),
                                         {"long_name": "dimensionless time", "units": "1"})})
        for name, (long_name, units) in diagnostics.VARIABLES.items():
            ds[name] = ("time", np.asarray([r[name] for r in self.rows]), {"long_name": long_name, "units": units})
        return ds


class SnapshotRecorder(Observer):
    """Keeps φ and p (float32) at t = 0, every ``interval`` of time, and at the end."""

    def __init__(self, interval: float | None):
        self.interval = interval
        self.times: list[float] = []
        self.phi: list[np.ndarray] = []
        self.p: list[np.ndarray] = []
        self._next = 0.0

    def _take(self, state):
        if self.times and state.t == self.times[-1]:
            return
        self.times.append(state.t)
        self.phi.append(state.phi.astype(np.float32))
        self.p.append(state.p.astype(np.float32))

    def start(self, stepper, state):
        if self.times:  # restored from a checkpoint: go on where it was
            return
        self._take(state)
        self._next = state.t + self.interval if self.interval else math.inf

    def export(self) -> dict:
        if not self.times:
            return {}
        return {"time": np.asarray(self.times), "phi": np.stack(self.phi), "p": np.stack(self.p),
                "next": np.float64(self._next)}

    def restore(self, data: dict) -> None:
        if not data:
            return
        self.times = [float(t) for t in data["time"]]
        self.phi = list(data["phi"])
        self.p = list(data["p"])
        self._next = float(data["next"])

    def observe(self, stepper, state, dt):
        if state.t >= self._next * (1 - 1e-12):
            self._take(state)
            while self._next <= state.t * (1 + 1e-12):
                self._next += self.interval

    def finish(self, stepper, state):
        self._take(state)

    def dataset(self) -> xr.Dataset:
        coords = {"snapshot_time": ("snapshot_time", np.asarray(self.times),
                                    {"long_name": "time of the field snapshots", "units": "1"})}
        ds = xr.Dataset(coords=coords)
        ds["phi"] = (("snapshot_time", "x", "y", "z"), np.stack(self.phi),
                     {"long_name": "level set function (membrane at phi = 0, negative inside)", "units": "1"})
        ds["pressure"] = (("snapshot_time", "x", "y", "z"), np.stack(self.p),
                          {"long_name": "pressure (zero mean)", "units": "1"})
        return ds


class ProgressLogger(Observer):
    """A log line every ``every_seconds`` of wall time: step, t, dt, e, τ, drift, steps/s, ETA."""

    def __init__(self, t_end: float, every_seconds: float = 10.0, diagnostics: DiagnosticsRecorder | None = None,
                 tty: bool | None = None):
        self.t_end = t_end
        self.tty = sys.stderr.isatty() if tty is None else tty
        self.every = every_seconds
        self.diagnostics = diagnostics
        self._wall0 = self._last = 0.0
        self._step0 = 0

    def start(self, stepper, state):
        self._wall0 = self._last = _time.perf_counter()
        self._step0 = state.step

    def observe(self, stepper, state, dt):
        now = _time.perf_counter()
        if now - self._last < self.every:
            return
        self._last = now
        rate = (state.step - self._step0) / max(now - self._wall0, 1e-9)
        eta = (self.t_end - state.t) / dt / rate if dt > 0 and rate > 0 else math.inf
        row = self.diagnostics.rows[-1] if self.diagnostics and self.diagnostics.rows else {}
        if self.tty:
            frac = min(state.t / self.t_end, 1.0) if self.t_end > 0 else 1.0
            bar = "#" * int(30 * frac)
            sys.stderr.write(f"\r[{bar:<30}] {100 * frac:5.1f}% step {state.step} t={state.t:.4g} "
                             f"e={row.get('energy', math.nan):.4f} {rate:.0f} steps/s ETA {eta:.0f} s ")
            sys.stderr.flush()
            return
        log.info("step %d t=%.5g dt=%.3g e=%.5f tau=%.5f area_drift=%.2e  %.1f steps/s, ETA %.0f s",
                 state.step, state.t, dt, row.get("energy", math.nan), row.get("reduced_volume", math.nan),
                 row.get("area_drift", math.nan), rate, eta)


def run_dataset(grid: Grid, params: Params, diag: DiagnosticsRecorder, snaps: SnapshotRecorder,
                extra_attrs: dict | None = None, stop_reason: str = "") -> xr.Dataset:
    """The self-describing output of a run: diagnostics on ``time``, snapshots on ``snapshot_time``."""
    ds = grid_dataset(grid).merge(diag.dataset()).merge(snaps.dataset())
    ds.attrs.update(grid.to_attrs())
    ds.attrs.update(provenance({"params": params.to_dict(), **(extra_attrs or {})}))
    ds.attrs["title"] = "vesiflow relaxation run"
    ds.attrs["stop_reason"] = stop_reason
    return ds


class _SignalFlag:
    """Turns SIGTERM/SIGINT into a flag the loop checks after each step (main thread only)."""

    def __init__(self):
        self.received: int | None = None
        self._old = {}

    def __enter__(self):
        import threading

        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame):
        self.received = signum

    def __exit__(self, *exc):
        for sig, handler in self._old.items():
            signal.signal(sig, handler)
        return False


def simulate(phi0: np.ndarray, grid: Grid, params: Params | dict | None = None, *, threads: int | None = None,
             observers: Sequence[Observer] = (), state: State | None = None,
             extra_attrs: dict | None = None, checkpoint: str | os.PathLike | None = None,
             live_diagnostics: str | os.PathLike | None = None, keep_checkpoint: bool = False,
             wisdom_file=True) -> xr.Dataset:
    """Relax the vesicle ``phi0`` (shape ``grid.shape``, φ < 0 inside) with the model of §3.1.

    Parameters
    ----------
    params : :class:`~vesiflow.model.params.Params` or a dict of its fields (validated).
    threads : FFTW threads (default: the cores available).
    observers : further :class:`Observer` objects (e.g. a checkpointer).
    state : resume from this state instead of ``phi0`` at t = 0.
    checkpoint : path of the checkpoint file (:mod:`vesiflow.runs.checkpoint`). If it exists and matches
        ``phi0``, the grid and the parameters, the run resumes from it (a mismatch raises
        :class:`~vesiflow.runs.checkpoint.CheckpointMismatch`); it is rewritten every
        ``params.checkpoint_every_steps`` steps or ``params.checkpoint_every_seconds`` of wall
        time, and on SIGTERM/SIGINT, after which :class:`SimulationInterrupted` is raised. It
        is removed when the run completes unless ``keep_checkpoint`` (a caller that still has
        to write the result removes it itself once the result is safe).
    live_diagnostics : path of a tab-separated file that receives every diagnostics row as it is
        recorded (flushed and synced).
    wisdom_file : where the fluid solver's FFTW wisdom is kept between runs
        (:class:`~vesiflow.numerics.fluid.FluidSolver`): default ``True``, the file named by
        ``$VESIFLOW_FFTW_WISDOM`` or else one in the user cache directory, so that a case plans
        its transforms in milliseconds instead of 0.4 s (64³) or 2.9 s (128³) of CPU; ``False``:
        in memory only.

    Returns
    -------
    xarray.Dataset with the diagnostics of :data:`vesiflow.runs.diagnostics.VARIABLES` on ``time``,
    ``phi`` and ``pressure`` snapshots (float32) on ``snapshot_time``, CF attributes and
    provenance (version, git commit, parameters).
    """
    params = params if isinstance(params, Params) else Params.from_dict(params)
    stepper = Stepper(grid, params, threads=threads, wisdom_file=wisdom_file)
    fresh = stepper.initial_state(phi0)
    if state is None:
        state = fresh
    if params.dt is not None:
        stepper.check_dt(params.dt)
    diag = DiagnosticsRecorder(params.diagnostics_every, live_path=live_diagnostics, pinch_cells=params.pinch_cells)
    snaps = SnapshotRecorder(params.output_interval)
    watchers: list[Observer] = [diag, snaps, ProgressLogger(params.t_end, diagnostics=diag), *observers]
    saver = None
    if checkpoint is not None:
        from vesiflow.runs import checkpoint as ckpt

        fp = ckpt.fingerprint(phi0, grid, params)
        if Path(checkpoint).exists():
            state, d, sn = ckpt.load(checkpoint, fp)
            diag.restore(d)
            snaps.restore(sn)
            ckpt.announce_resume(checkpoint, state, params.t_end)
        saver = ckpt.Checkpointer(checkpoint, fp, params.checkpoint_every_steps, params.checkpoint_every_seconds,
                                  collect=lambda: (diag.export(), snaps.export()))
        watchers.append(saver)
    for w in watchers:
        w.start(stepper, state)
    if diag.rows:       # the initial shape's thinnest part: whether its step keeps time (issue 18)
        stepper.thin_cells = float(diag.rows[0]["min_thickness_cells"])
    with _SignalFlag() as flag:
        state, reason = _loop(stepper, state, params, watchers, diag, flag, saver)
    for w in watchers:
        w.finish(stepper, state)
    if saver is not None and not keep_checkpoint and Path(checkpoint).exists():
        os.unlink(checkpoint)
    log.info("finished at step %d, t = %.6g (%s)", state.step, state.t, reason)
    ds = run_dataset(grid, params, diag, snaps, extra_attrs, reason)
    dts = ds["dt"].values[np.isfinite(ds["dt"].values) & (ds["dt"].values > 0)] if "dt" in ds else []
    ds.attrs.update(stepping.time_scale_attrs(params, grid, stepper.reference_area,       # timeacc (issue 18)
                                              float(np.median(dts)) if len(dts) else 0.0, stepper.thin_cells))
    return ds


def _last_steps(dt: float, remaining: float) -> float:
    """The automatic step near ``t_end``: where ``dt`` would leave a sliver (``remaining < 2 dt``),
    the last two steps share the remaining time equally, so that no step is shorter than half of
    the stable one. A sliver matters in the stabilised scheme, whose velocity depends on the step
    (the stabiliser damps by ``1 + dt·σ(k)``; the selective symbol's cut moves with dt): a last
    step of 1e-3 dt reports the nearly undamped explicit response of the final shape, with a
    max |u| well above that of the step before (docs/validation.md, "The last step")."""
    if remaining <= dt:
        return remaining
    if remaining < 2.0 * dt:
        return 0.5 * remaining
    return dt


def _loop(stepper, state, params, watchers, diag, flag, saver):
    """Step until a stopping rule fires; returns ``(state, reason)``."""
    reason = "t_end"
    speed = None   # max |state.u| when known (after each step: the step's own, Stepper.last_speed)
    while True:
        if flag.received is not None:
            name = signal.Signals(flag.received).name
            if saver is not None:
                saver.write_now()
                raise SimulationInterrupted(f"{name} at step {state.step}, t = {state.t:.6g}: checkpoint written to "
                                            f"{saver.path}; run the same command again to resume")
            raise SimulationInterrupted(f"{name} at step {state.step}, t = {state.t:.6g} (no checkpoint configured)")
        if state.t >= params.t_end * (1 - 1e-12):
            break
        if params.max_steps is not None and state.step >= params.max_steps:
            reason = "max_steps"
            break
        dt = params.dt if params.dt is not None else _last_steps(stepper.stable_dt(state, speed=speed),
                                                                  params.t_end - state.t)
        dt = min(dt, params.t_end - state.t)
        try:
            with np.errstate(over="raise", invalid="raise", divide="raise"):
                new = stepper.step(state, dt)
        except (FloatingPointError, ValueError) as err:
            if isinstance(err, ValueError) and "finite" not in str(err):
                raise
            raise SimulationError(f"blow-up at step {state.step + 1}, t = {state.t + dt:.6g}: the step failed "
                                  f"({type(err).__name__}: {err}); last max |u| = "
                                  f"{max(float(np.abs(c).max()) for c in state.u):.3g}, dt = {dt:.3g}") from err
        dt = new.t - state.t
        state = new
        speed = stepper.last_speed   # max |state.u|, taken once per step (the step's own)
        if not math.isfinite(speed) or speed > BLOWUP_VELOCITY:
            raise SimulationError(f"blow-up at step {state.step}, t = {state.t:.6g}: max |u| = {speed:.3g} "
                                  f"(bound {BLOWUP_VELOCITY:g}); dt = {dt:.3g}")
        try:
            with np.errstate(over="raise", invalid="raise", divide="raise"):
                for w in watchers:
                    w.observe(stepper, state, dt)
        except FloatingPointError as err:
            raise SimulationError(f"non-finite diagnostics at step {state.step}, t = {state.t:.6g} "
                                  f"({err}); max |u| = {speed:.3g}, dt = {dt:.3g}") from err
        except integrals.DegenerateShapeError as err:
            # a blow-up that the velocity bound has not caught yet: the zero set no longer
            # encloses a region (e.g. V < 0 by marching cubes after the membrane tore)
            raise SimulationError(f"blow-up at step {state.step}, t = {state.t:.6g}: the shape degenerated "
                                  f"({err}); max |u| = {speed:.3g}, dt = {dt:.3g}") from err
        if (params.equilibrium_tol is not None and state.step % params.diagnostics_every == 0
                and diag.relative_energy_rate() < params.equilibrium_tol):
            reason = "equilibrium"
            break
        if (params.stationary_window is not None and state.step % params.diagnostics_every == 0
                and diag.stationary(params.stationary_window, params.stationary_velocity, params.stationary_rate)):
            reason = "stationary"
            log.info("stationary at step %d, t = %.6g: max|u| < %g and e, tau rates < %g over the last %g",
                     state.step, state.t, params.stationary_velocity, params.stationary_rate,
                     params.stationary_window)
            break
        if state.step % params.diagnostics_every == 0:
            message = diag.topology_stop(params.pinch_cells)
            if message:
                log.warning("stopping: %s", message)
                reason = message
                break
    return state, reason
