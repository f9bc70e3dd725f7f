"""Whole case of the default sweep on one thread: wall and CPU time, steps, CPU time in diagnostics.

The model and run sections of config/config.yaml with ``--gain`` (dt_gain) and ``--t-end``, the
sweep's shape family and τ at R0 = ``shape.equivalent_radius`` on an ``--n``³ grid, FFTW and
Numba on one thread, no checkpoints unless ``--checkpoint`` (a long run; its CPU time then
counts from the resume). Prints one line: times, steps, the share of the CPU time
spent in diagnostics.measure, the final e, τ and area drift, the constraint's response solves,
the redistancings; and a second line: the CPU time per step outside diagnostics (everything
else the run did, its setup, redistancings and output included, over its steps) against the
floor of ``bench/step.py`` (FFTW's 8 r2r transforms of one projection step, one thread), timed
after every 10th step of the run on a separate solver's plans (the median; its time is not
counted in the run's).

    python bench/case.py --n 64 --family prolate --tau 0.9 --gain 1000
    python bench/case.py --n 128 --family prolate --tau 0.9 --gain 1000 --checkpoint results/bench/case128.ckpt
    python bench/case.py --n 64 --family discocyte --tau 0.58 --R0 0.35 --t-end 0.04 --extra dt_gain=84,stationary_window=null

``--r0-transport-force``: the elastic force with the transport of r0 (``elastic_r0_transport``).
``--extra k=v,...`` sets Params fields (numbers, ``null``, ``true``/``false``, or words such as
``stabiliser_symbol=isotropic``) over the config's; ``--R0`` the shape's equivalent radius. A
third line gives the stop, the least and final e, the thinnest part, the energy law after the
transient (:func:`vesiflow.analysis.energy_law.energy_law`) and the run's ``time_axis``.
"""
import os, sys, time, argparse
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
import numba, yaml
ap = argparse.ArgumentParser()
ap.add_argument("--n", type=int, default=64); ap.add_argument("--family", default="prolate")
ap.add_argument("--tau", type=float, default=0.9); ap.add_argument("--gain", type=float, default=1000)
ap.add_argument("--t-end", type=float, default=0.05); ap.add_argument("--extra", default="")
ap.add_argument("--checkpoint", default=None, help="checkpoint file (rewritten every 120 s of wall time; a rerun resumes)")
ap.add_argument("--R0", type=float, default=None, help="equivalent radius (default: the config's shape.equivalent_radius, 0.2)")
ap.add_argument("--r0-transport-force", action="store_true",
                help="the variational elastic force with the transport of r0 (Params.elastic_r0_transport)")
args = ap.parse_args()
numba.set_num_threads(1)
from vesiflow.grid import Grid
from vesiflow.model import shapes
from vesiflow.runs import diagnostics, simulate as sim
import vesiflow
from pathlib import Path
cfg = yaml.safe_load((Path(__file__).resolve().parents[1] / "config" / "config.yaml").read_text())
params = {**cfg["model"], **cfg["run"], "dt_gain": args.gain, "t_end": args.t_end,
          "checkpoint_every_seconds": 120.0 if args.checkpoint else None}
sys.path.insert(0, str(Path(__file__).resolve().parent))
import step as _step  # noqa: E402
if args.r0_transport_force:
    params["elastic_r0_transport"] = True
params.update(_step.parse_extra(args.extra))
grid = Grid(args.n)
phi = getattr(shapes, args.family)(grid, args.tau, R0=args.R0 or cfg["shape"]["equivalent_radius"])
acc = {"diag": 0.0, "n": 0}
measure = diagnostics.measure
def timed(*a, **k):
    t0 = time.process_time(); r = measure(*a, **k); acc["diag"] += time.process_time() - t0; acc["n"] += 1; return r
diagnostics.measure = timed
from vesiflow.model import stepping
holder = {}
init = stepping.Stepper.__init__
def keep(self, *a, **k):
    init(self, *a, **k); holder["st"] = self
stepping.Stepper.__init__ = keep
# the floor of bench/step.py (FFTW's 8 r2r transforms of one projection step), timed after
# every FLOOR_EVERY-th step of the run itself, so that it shares the machine's state with the
# steps; its time is taken out of the run's
from vesiflow.numerics import fluid  # noqa: E402
_step.clock = time.process_time
FLOOR_EVERY = 10
ref = fluid.FluidSolver(grid, params["Re"], threads=1, **_step._FFTW_R2R)
floors = []
step0 = stepping.Stepper.step
def step_and_floor(self, state, dt, *a, **k):
    out = step0(self, state, dt, *a, **k)
    if out.step % FLOOR_EVERY == 0:
        t0 = time.process_time(); floors.append(_step.floor_ms(ref)); acc["floor"] += time.process_time() - t0
    return out
stepping.Stepper.step = step_and_floor
acc["floor"] = 0.0
t0, c0 = time.perf_counter(), time.process_time()
ds = sim.simulate(phi, grid, params, threads=1, checkpoint=args.checkpoint)
wall, cpu = time.perf_counter() - t0 - acc["floor"], time.process_time() - c0 - acc["floor"]
steps = int(ds.step[-1])
print(f"{vesiflow.__file__}: {args.family} {args.tau} n={args.n} gain={args.gain}: wall {wall:.1f} s, CPU {cpu:.1f} s, {steps} steps, "
      f"diagnostics {acc['diag']:.1f} s CPU in {acc['n']} records ({100*acc['diag']/cpu:.0f} %), "
      f"e {float(ds.energy[-1]):.9f} tau {float(ds.reduced_volume[-1]):.9f} area_drift {float(ds.area_drift[-1]):.6e} "
      f"load {os.getloadavg()[0]:.1f}; response solves {getattr(holder['st'], 'response_solves', 'n/a')}, CFL retries {holder['st'].rejections}", flush=True)
import statistics  # noqa: E402
import numpy as np  # noqa: E402
floor = statistics.median(floors) if floors else float("nan")
per_step = 1e3 * (cpu - acc["diag"]) / steps
count = int(ds.redistance_count[-1]) if "redistance_count" in ds else 0
from vesiflow.analysis.energy_law import energy_law  # noqa: E402
law = energy_law(ds)
e = ds.energy.values
print(f"stop {ds.attrs.get('stop_reason')!r} at t = {float(ds.time[-1]):.4g}; e least {e.min():.6f} (t = {float(ds.time[e.argmin()]):.4g}), "
      f"end {e[-1]:.6f}; thinnest part {np.nanmin(ds.min_thickness_cells.values):.2f} cells; energy law after the transient: "
      f"largest rise {law.max_rise:.2e}, {law.rises} of {law.checked} records rising; time_axis {ds.attrs.get('time_axis')!r}", flush=True)
print(f"per step outside diagnostics {per_step:.1f} ms CPU (setup, {count} redistancings and output included), "
      f"floor {floor:.1f} ms (median of {len(floors)}, {min(floors, default=float('nan')):.1f}-{max(floors, default=float('nan')):.1f}, "
      f"timed every {FLOOR_EVERY} steps during the run): ratio {per_step / floor:.2f}", flush=True)
