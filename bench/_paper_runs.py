"""What the benches of the paper's long runs share (issue 17): the paper's two shapes and the
default sweep's model at the sweep's step (config/config.yaml: the paper's Re, We, Wc, the global
area constraint κ = 1e6, stabilised steps at ``dt_gain`` 1000), and a stepper that knows the
case's reference area S0, and the checkpoint arguments of the benches that step on from a long
run's checkpoint. Used by ``long_runs.py``, ``pole_stretch.py``, ``redistance_kick.py``,
``redistance_response.py``, ``redistance_schedule.py`` and ``step_trace.py``."""
from vesiflow.grid import Grid
from vesiflow.model import shapes, stepping
from vesiflow.model.params import Params
from vesiflow.runs import checkpoint

PAPER_CASES = ("paper-ellipsoid", "paper-dumbbell")


def paper_shape(case: str, grid: Grid):
    """φ of the paper's ellipsoid or dumbbell (§3.2) on ``grid``."""
    if case == "paper-ellipsoid":
        return shapes.ellipsoid(grid, **shapes.PAPER_ELLIPSOID)
    if case == "paper-dumbbell":
        return shapes.dumbbell(grid, **shapes.PAPER_DUMBBELL)
    raise ValueError(f"case must be one of {PAPER_CASES}, got {case!r}")


def sweep_model(**run) -> Params:
    """The default sweep's model at its step, with the run keys ``run`` (t_end, redistance_every, ...)."""
    return Params(**{"time_stepping": "stabilised", "dt_gain": 1000.0, "area_constraint": 1e6, "t_end": 10.0, **run})


def stepper_for(case: str, grid: Grid, params: Params) -> stepping.Stepper:
    """A one-thread :class:`~vesiflow.model.stepping.Stepper` whose area constraint holds the
    area S0 of the case's initial shape (what a run of the case started from t = 0 holds)."""
    stepper = stepping.Stepper(grid, params, threads=1)
    stepper.initial_state(paper_shape(case, grid))
    return stepper


def add_checkpoint_arguments(ap) -> None:
    """The positional ``checkpoint`` (of ``long_runs.py --checkpoint``) and ``--case`` (the run's
    case, whose initial shape gives the reference area S0) of an argparse parser."""
    ap.add_argument("checkpoint", help="a checkpoint of bench/long_runs.py --case paper-...")
    ap.add_argument("--case", choices=PAPER_CASES, default="paper-dumbbell",
                    help="the run's case (its initial shape gives the reference area S0)")


def load_checkpoint(path):
    """``(state, grid)`` of a long run's checkpoint (the grid: N³ from φ's shape)."""
    state = checkpoint.load(path)[0]
    return state, Grid(state.phi.shape[0])
