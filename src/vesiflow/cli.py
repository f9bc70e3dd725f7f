"""The ``vesiflow`` command line: ``init``, ``run``, ``reduce``, ``plot`` (each with ``--help``).

Every input is validated before any work; a bad value is reported with the field, the value
and the allowed range, the exit status is 2 and nothing is written.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

__all__ = ["main"]

log = logging.getLogger("vesiflow.cli")

_PRIMITIVES = {"sphere": ("radius",), "ellipsoid": ("a", "b", "c"), "torus": ("R", "r"),
               "dumbbell": ("alpha", "w", "r")}
_FAMILIES = ("oblate", "prolate", "dumbbell-family", "discocyte", "stomatocyte")


class UsageError(ValueError):
    """Bad input: reported without a traceback, exit status 2."""


def _load_params(path: str | None, section: str | None, family: str | None = None) -> dict:
    """Parameters from a YAML file: the whole file, or the merge of the comma-separated
    top-level sections (e.g. ``model,run`` of the workflow config), in their order. The section
    ``family_run`` (the workflow config's per-family run keys) contributes its entry for
    ``family``, the initial shape's family (nothing when it has none), as the workflow does for
    a sweep case."""
    if path is None:
        return {}
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise UsageError(f"cannot read parameter file {path}: {exc}") from exc
    if not isinstance(data, dict):
        raise UsageError(f"parameter file {path} must hold a mapping of parameter names to values")
    if section:
        merged = {}
        for name in section.split(","):
            if name not in data:
                raise UsageError(f"parameter file {path} has no section {name!r} (sections: {sorted(data)})")
            if not isinstance(data[name], dict):
                raise UsageError(f"section {name!r} of {path} must be a mapping")
            part = data[name]
            if name == "family_run":
                part = part.get(family, {}) if family is not None else {}
                if not isinstance(part, dict):
                    raise UsageError(f"section family_run of {path}: the entry of {family!r} must be a mapping "
                                     f"of run keys, got {part!r}")
            merged.update(part)
        data = merged
    else:
        _refuse_sectioned(path, data)
    return data


def _refuse_sectioned(path: str, data: dict) -> None:
    """A file of sections (the workflow's config/config.yaml) given without ``--section``: name
    the sections that hold solver parameters instead of reporting them as unknown parameters."""
    from dataclasses import fields

    from vesiflow.model.params import Params

    known = {f.name for f in fields(Params)}
    sections = [k for k, v in data.items() if isinstance(v, dict) and k not in known]
    if not sections:
        return
    solver = [k for k in sections if data[k] and set(data[k]) <= known]
    hint = (f"pass --section {','.join(solver)} to take the solver parameters from its "
            f"{' and '.join(repr(k) for k in solver)} section{'s' if len(solver) > 1 else ''}"
            if solver else "pass --section with the sections that hold solver parameters")
    raise UsageError(f"parameter file {path} is divided into sections ({', '.join(sections)}), like the "
                     f"workflow's config/config.yaml; {hint}")


def _cmd_init(args) -> None:
    from vesiflow.grid import Grid
    from vesiflow.model import shapes
    from vesiflow.runs.cases import CaseSpec, write_initial_shape
    from vesiflow.runs.io import grid_dataset, level_set_variable, provenance, write_netcdf

    if args.shape in _FAMILIES:
        if args.tau is None:
            raise UsageError(f"--tau is required for the {args.shape} family")
        family = "dumbbell" if args.shape == "dumbbell-family" else args.shape
        spec = CaseSpec(family, args.tau, args.n, args.R0 if args.R0 is not None else shapes.DEFAULT_R0,
                        perturbation=args.perturbation, mode=args.mode, seed=args.seed)
        write_initial_shape(spec, args.output)
        return
    if args.perturbation:
        raise UsageError(f"--perturbation: only the families {shapes.REVOLVED} take one, not {args.shape}")
    names = _PRIMITIVES[args.shape]
    values = {k: getattr(args, k) for k in names}
    missing = [k for k, v in values.items() if v is None]
    if missing:
        raise UsageError(f"--{' --'.join(missing)} required for a {args.shape}")
    grid = Grid(args.n)
    phi, info = getattr(shapes, args.shape)(grid, **values, info=True)
    ds = grid_dataset(grid)
    ds["phi"] = level_set_variable(phi)
    ds.attrs.update(provenance({"shape": args.shape, **values}))
    ds.attrs.update(info.to_attrs())
    ds.attrs.update({"case": f"{args.shape}-n{args.n}", "family": args.shape, "tau_target": info.tau})
    write_netcdf(ds, args.output)


def _input_family(path: str) -> str | None:
    """The ``family`` attribute of an initial-shape file (None without one)."""
    import xarray as xr

    from vesiflow.runs.io import check_input_file

    check_input_file(path, "initial shape")
    with xr.open_dataset(path) as ds:
        return ds.attrs.get("family")


def _cmd_run(args) -> None:
    from vesiflow.model.params import Params
    from vesiflow.runs.cases import run_case

    family = None
    if args.section and "family_run" in args.section.split(","):
        family = _input_family(args.input)
    params = _load_params(args.params, args.section, family)
    for item in args.set or []:
        key, _, value = item.partition("=")
        if not _:
            raise UsageError(f"--set expects KEY=VALUE, got {item!r}")
        import yaml

        value = yaml.safe_load(value)
        if isinstance(value, str):  # YAML 1.1 reads 1.0e6 (no exponent sign) as a string
            try:
                value = float(value)
            except ValueError:
                pass
        params[key] = value
    Params.from_dict(params)  # validate before reading the input or writing anything
    run_case(args.input, params, args.output, threads=args.threads)


def _cmd_reduce(args) -> None:
    from vesiflow.analysis.sweep import write_case_summary, write_sweep
    from vesiflow.runs.io import check_input_file

    if args.what == "case" and len(args.inputs) != 1:
        raise UsageError("reduce case takes exactly one run.nc")
    for path in args.inputs:
        check_input_file(path, "run" if args.what == "case" else "case summary")
    if args.what == "case":
        write_case_summary(args.inputs[0], args.output)
    else:
        write_sweep(args.inputs, args.output)


def _cmd_plot(args) -> None:
    from vesiflow.analysis import plotting
    from vesiflow.runs.io import check_input_file

    check_input_file(args.input, "sweep")
    plotting.FIGURES[args.figure](args.input, args.output)


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="vesiflow", description="Eulerian level-set relaxation of lipid vesicles "
                                 "(Milcent 2011).")
    ap.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("init", help="write an initial shape to netCDF")
    p.add_argument("shape", choices=sorted(_PRIMITIVES) + list(_FAMILIES),
                   help="a shape with explicit parameters, or a family at a target --tau")
    p.add_argument("-n", type=int, default=32, help="cells per axis of the [0,1]^3 grid (default 32)")
    p.add_argument("--tau", type=float, help="target reduced volume (families)")
    p.add_argument("--R0", type=float, help="equivalent-sphere radius sqrt(S/4 pi) of a family")
    p.add_argument("--perturbation", type=float, default=0.0,
                   help="discocyte, stomatocyte: amplitude (fraction of R0) of an off-axisymmetric normal "
                        "displacement of the zero set (default 0: the branch's axisymmetric shape)")
    p.add_argument("--mode", type=int, default=2, help="azimuthal mode m of the perturbation (default 2)")
    p.add_argument("--seed", type=int, default=0, help="seed of the perturbation's phase (default 0)")
    for name in sorted({k for v in _PRIMITIVES.values() for k in v}):
        p.add_argument(f"--{name}", type=float, help=f"shape parameter {name}")
    p.add_argument("-o", "--output", required=True, help="output netCDF file")
    p.set_defaults(func=_cmd_init)

    p = sub.add_parser("run", help="relax an initial shape with the solver")
    p.add_argument("input", help="initial shape (netCDF from `vesiflow init`)")
    p.add_argument("--params", help="YAML file of solver parameters (vesiflow.model.params.Params fields)")
    p.add_argument("--section", help="comma-separated sections of the YAML file to merge, e.g. model,run; "
                   "family_run takes the workflow config's entry for the initial shape's family, as the sweep does "
                   "(model,run,family_run)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override one parameter")
    p.add_argument("--threads", type=int, default=None, help="FFTW threads")
    p.add_argument("-o", "--output", required=True, help="output run netCDF file")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("reduce", help="summarise a run, or gather case summaries into a sweep dataset")
    p.add_argument("what", choices=("case", "sweep"))
    p.add_argument("inputs", nargs="+")
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(func=_cmd_reduce)

    p = sub.add_parser("plot", help="draw a figure of a sweep dataset")
    p.add_argument("figure", choices=("phase_diagram", "shape_gallery", "time_series", "cross_sections"))
    p.add_argument("input", help="sweep.nc")
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(func=_cmd_plot)
    return ap


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.verbose:
        logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from vesiflow.runs.simulate import SimulationError, SimulationInterrupted

    try:
        args.func(args)
    except SimulationInterrupted as exc:
        print(f"vesiflow {args.command}: interrupted: {exc}", file=sys.stderr)
        return 3
    except SimulationError as exc:
        print(f"vesiflow {args.command}: the run failed: {exc}", file=sys.stderr)
        return 1
    except (UsageError, ValueError) as exc:
        print(f"vesiflow {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
