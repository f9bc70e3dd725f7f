"""Cost of one step of the default sweep's model (stepping.Stepper.step), its breakdown and the FFT floor.

The model is the default sweep's: the ``model`` section of ``config/config.yaml`` (``--config``)
and its ``run`` section, merged as the workflow merges them for a case (``dt_gain`` 1000 …),
read into ``Params`` (scheme, area constraint, parameters, step); ``--scheme``, ``--kappa`` and
``--dt-gain`` override it. Shape (``--shape``): the paper's ellipsoid (a = b = 0.35, c = 0.1,
τ ≈ 0.6) scaled to the box, or a sweep case (``prolate:0.9``); dt from the stability limits at
every step (``Stepper.stable_dt``, as a run takes it). Threads: ``--threads`` (default 1, as the
sweep runs one case per core) for FFTW and every Numba kernel.

After ``--warm`` warm-up steps (numba compilation, FFTW plans), ``--steps`` steps are timed one
by one, each followed by one timing of the *floor*: the 8 real-to-real 3-D transforms that one
projection step needs (three Helmholtz solves of two DSTs, one Poisson solve of two DCTs), run
on a separate solver's FFTW plans, so that floor and step share the machine's load. The floor is
always FFTW's eight 3-D r2r plans (a solver made with ``dst1="fftw"``), the issue's reference,
even though the stepped solver takes the DST-I of the velocity by a real DFT (``dst1="rfft"``,
cheaper than FFTW's r2r). The table
gives per N the medians over those steps of the time in *forces* (band box + geometry + bending
and elastic forces + scatter), *fluid* (FluidSolver.step and the implicit constraint's
rank-one correction), *transport* (WENO5 of φ and r0, one pass on the transport box),
*filter* (``filter_order``, 0 by default) and the amortised costs of what is not done every
step: *constraint* (the fluid solves of the implicit constraint's response, total time / steps;
``solves`` of them in the timed steps) and *diagnostics* (one ``diagnostics.measure`` per
``run.diagnostics_every`` steps, with the thickness one row in ``THICKNESS_EVERY``, over that
interval; ``/record`` a row with the thickness) and *redist* (``redistance_every``: the
redistancings and the spread's per-step increments, total time / steps; time ``--steps`` to a
multiple of ``redistance_every`` to amortise them fully). Clock (``--clock``): the process's CPU time by
default with one thread (what the step costs, whatever else runs on the machine), wall time
otherwise. ``step`` is the median of the
step without the constraint's solves and the redistancing plus their amortised costs; ``ratio`` = step / floor.
``peak MB``: the process's peak resident memory so far (sizes run in the order given: the
largest N's peak is its own). ``--full`` also times the whole-grid evaluation (box=False) for comparison; ``--numpy-forces``
the numpy force path.

The last line is machine-readable: ``N=64 step_ms=<step>``.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import time
import types
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numba  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

from vesiflow.grid import Grid  # noqa: E402
from vesiflow.model import shapes  # noqa: E402
from vesiflow.model.params import Params  # noqa: E402
from vesiflow.model import stepping  # noqa: E402
from vesiflow.model.stepping import Stepper  # noqa: E402
from vesiflow.numerics import fluid, forces  # noqa: E402
from vesiflow.runs import diagnostics  # noqa: E402

CONFIG = Path(__file__).resolve().parents[1] / "config" / "config.yaml"


def parse_extra(text: str) -> dict:
    """The ``--extra k=v,...`` of the benches that take Params fields over the config's: each
    value ``null`` (None), ``true``/``false``, an integer, a number, or else the word itself
    (e.g. ``stabiliser_symbol=isotropic``)."""
    out = {}
    for kv in filter(None, text.split(",")):
        key, value = kv.split("=")
        if value in ("null", "true", "false"):
            out[key] = {"null": None, "true": True, "false": False}[value]
            continue
        for kind in (int, float):
            try:
                out[key] = kind(value)
                break
            except ValueError:
                continue
        else:
            out[key] = value
    return out


def sweep_config(path=CONFIG) -> tuple[dict, int]:
    """The solver parameters of the workflow config, its ``model`` and ``run`` sections merged
    as the workflow merges them for a case (``workflow/rules/common.smk``; ``run.dt_gain`` 1000
    is the default sweep's step, ``Params``' default is 100), and its ``run.diagnostics_every``."""
    cfg = yaml.safe_load(Path(path).read_text())
    run = cfg.get("run", {})
    every = run.get("diagnostics_every", Params().diagnostics_every)
    return {**cfg.get("model", {}), **run}, int(every)


#: the clock of every timing here (and of the Stepper's breakdown): see --clock
clock = time.perf_counter


def floor_ms(solver: fluid.FluidSolver) -> float:
    """One execution of the 8 transforms of a walled projection step (ms): the plans of a solver
    made with ``dst1="fftw"`` (FFTW's 3-D r2r plans, the issue's reference, whatever the stepped
    solver uses)."""
    t0 = clock()
    for plan in solver.plans.values():
        plan.execute()
    return 1e3 * (clock() - t0)


#: the floor's solver: FFTW's 3-D r2r plans (``dst1="fftw"``; older sources have only those)
_FFTW_R2R = {"dst1": "fftw"} if hasattr(fluid, "DST1_METHODS") else {}


def initial_shape(grid: Grid, shape: str) -> np.ndarray:
    """``paper-ellipsoid`` or ``<family>:<tau>`` (a sweep case: ``prolate:0.9``, R0 = 0.2)."""
    if shape == "paper-ellipsoid":
        return shapes.ellipsoid(grid, **shapes.PAPER_ELLIPSOID)
    family, tau = shape.split(":")
    return getattr(shapes, family)(grid, float(tau), R0=0.2)


def bench(n: int, params: Params, steps: int, warm: int, threads: int, every: int, box: bool = True,
          diag: bool = True, shape: str = "paper-ellipsoid") -> dict:
    grid = Grid(n)
    phi = initial_shape(grid, shape)
    timings: dict = {}
    st = Stepper(grid, params, threads=threads, box=box, timings=timings)
    ref = fluid.FluidSolver(grid, params.Re, threads=threads, **_FFTW_R2R)
    s = st.initial_state(phi)
    for _ in range(warm):
        s = st.step(s, st.stable_dt(s))
        floor_ms(ref)
    solves0 = getattr(st, "response_solves", 0)
    total, floor = [], []
    parts = {"forces": [], "fluid": [], "transport": [], "filter": [], "constraint": [], "redistance": []}
    diag_ms, diag_full = [], []
    for k in range(steps):
        timings.clear()
        t0 = clock()
        # as simulate takes it: with the max |u| of the step that made s (older sources: from s)
        dt = st.stable_dt(s, speed=st.last_speed) if hasattr(st, "last_speed") else st.stable_dt(s)
        s = st.step(s, dt)
        total.append(1e3 * (clock() - t0))
        for key in parts:
            parts[key].append(1e3 * timings.get(key, 0.0))
        floor.append(floor_ms(ref))
        if diag and k % max(1, steps // 5) == 0:
            every_row = {"thickness": False} if hasattr(diagnostics, "THICKNESS_EVERY") else {}
            t0 = clock()
            diagnostics.measure(st, s, dt, **every_row)
            diag_ms.append(1e3 * (clock() - t0))
            t0 = clock()
            diagnostics.measure(st, s, dt)
            diag_full.append(1e3 * (clock() - t0))
    med = statistics.median
    constraint = sum(parts["constraint"]) / steps
    redist = sum(parts["redistance"]) / steps
    step = med([a - b - c for a, b, c in zip(total, parts["constraint"], parts["redistance"])]) + constraint + redist
    geo = st.last_geometry
    return {"N": n, "step": step, "min": min(total), "floor": med(floor),
            **{key: med(v) for key, v in parts.items() if key not in ("constraint", "redistance")},
            "fluid": med([a - b for a, b in zip(parts["fluid"], parts["constraint"])]),
            "constraint": constraint, "redistance": redist, "solves": getattr(st, "response_solves", 0) - solves0,
            "diag_record": med(diag_full) if diag_ms else float("nan"),
            # rows without the thickness, and one in THICKNESS_EVERY with it (runs.simulate)
            "diagnostics": (med(diag_ms) + (med(diag_full) - med(diag_ms)) / getattr(diagnostics, "THICKNESS_EVERY", 1))
            / every
            if diag_ms else float("nan"),
            "box": geo.box_shape, "box_fraction": float(np.prod(geo.box_shape)) / grid.size, "dt": st.last_dt,
            "rejections": st.rejections}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[32, 64, 128])
    ap.add_argument("--steps", type=int, default=15)
    ap.add_argument("--warm", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1, help="FFTW and Numba threads (default 1)")
    ap.add_argument("--shape", default="paper-ellipsoid",
                    help="paper-ellipsoid (default) or a sweep case <family>:<tau>, e.g. prolate:0.9 (R0 = 0.2)")
    ap.add_argument("--config", default=str(CONFIG), help="workflow config whose model section is timed")
    ap.add_argument("--full", action="store_true", help="also time the full-grid force evaluation")
    ap.add_argument("--scheme", choices=("explicit", "stabilised"), default=None, help="override time_stepping")
    ap.add_argument("--kappa", type=float, default=None, help="override area_constraint (0: off)")
    ap.add_argument("--dt-gain", type=float, default=None, help="override dt_gain")
    ap.add_argument("--filter-order", type=int, default=None, help="override filter_order")
    ap.add_argument("--response-tol", type=float, default=None, help="override constraint_response_tol")
    ap.add_argument("--no-diagnostics", action="store_true", help="do not time diagnostics.measure")
    ap.add_argument("--clock", choices=("cpu", "wall"), default=None,
                    help="cpu: process CPU time (default with --threads 1: robust to other jobs on the "
                         "machine); wall: perf_counter (default with more threads)")
    ap.add_argument("--numpy-forces", action="store_true", help="forces by the numpy path, not the Numba kernels")
    args = ap.parse_args(argv)
    global clock
    use_cpu = args.clock == "cpu" or (args.clock is None and args.threads == 1)
    clock = time.process_time if use_cpu else time.perf_counter
    stepping._time = types.SimpleNamespace(perf_counter=clock)   # the Stepper's breakdown alike
    forces._KERNELS = not args.numpy_forces
    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    model, every = sweep_config(args.config)
    for key, value in (("time_stepping", args.scheme), ("area_constraint", args.kappa),
                       ("dt_gain", args.dt_gain), ("filter_order", args.filter_order),
                       ("constraint_response_tol", args.response_tol)):
        if value is not None:
            model[key] = value
    params = Params.from_dict(model)
    print(f"cores: {os.cpu_count()}, load average: {os.getloadavg()[0]:.2f}; threads {args.threads}; "
          f"{'CPU' if use_cpu else 'wall'} time; {args.shape}; "
          f"model {model} (from {args.config}); diagnostics every {every} steps; "
          f"forces by {'numpy' if args.numpy_forces else 'numba kernels'}")
    print(f"{'N':>4s} {'forces':>6s} {'floor':>7s} {'step':>7s} {'ratio':>5s} {'(min)':>7s} {'forces':>7s} "
          f"{'fluid':>7s} {'transp':>7s} {'filter':>6s} {'constr':>6s} {'solves':>6s} {'redist':>6s} {'diag':>6s} "
          f"{'/record':>7s} {'peak MB':>7s}  box")
    rows = {}
    for n in args.sizes:
        for box in ((True, False) if args.full else (True,)):
            steps = args.steps if n < 128 else max(5, args.steps // 3)
            r = bench(n, params, steps, args.warm, args.threads, every, box=box, diag=not args.no_diagnostics,
                      shape=args.shape)
            if box:
                rows[n] = r
            print(f"{n:4d} {'box' if box else 'full':>6s} {r['floor']:7.1f} {r['step']:7.1f} "
                  f"{r['step'] / r['floor']:5.2f} {r['min']:7.1f} {r['forces']:7.1f} {r['fluid']:7.1f} "
                  f"{r['transport']:7.1f} {r['filter']:6.1f} {r['constraint']:6.1f} {r['solves']:3d}/{steps:<2d} "
                  f"{r['redistance']:6.1f} {r['diagnostics']:6.1f} {r['diag_record']:7.1f} "
                  f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:7.0f}  {r['box']} "
                  f"({100 * r['box_fraction']:.0f} % of the grid), last dt {r['dt']:.3g}, "
                  f"{r['rejections']} CFL retries", flush=True)
    n = 64 if 64 in rows else max(rows)
    print(f"N={n} floor_ms={rows[n]['floor']:.1f} step/floor={rows[n]['step'] / rows[n]['floor']:.2f} "
          f"(response solves {rows[n]['solves']} in the {args.steps if n < 128 else max(5, args.steps // 3)} "
          f"timed steps after {args.warm} warm-up steps, amortised over them)")
    print(f"N={n} step_ms={rows[n]['step']:.1f}")


if __name__ == "__main__":
    main()
