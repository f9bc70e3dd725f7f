"""Records what a process draws with matplotlib, for the per-rule tests of the figure rules.

:func:`install` wraps the plotting methods of matplotlib's Axes (and Axes3D) and the
constructors of the polygon collections, and ``Figure.savefig``. Each outermost call
(``semilogy`` calling ``plot`` counts once) is kept with the data passed to it, as a
:func:`fingerprint`; when a figure is saved to ``<path>``, ``<spy dir>/<path>.json`` gets its
calls and its texts (titles, axis labels, legend entries). The record says what the figure
function plotted, not how matplotlib rendered it, so it does not change with matplotlib's
version or fonts.
"""

from __future__ import annotations

import functools
import json
import os
import threading
from pathlib import Path

import numpy as np

#: Axes methods that put data on a figure (those a class lacks are skipped).
PLOT_METHODS = (
    "plot", "semilogx", "semilogy", "loglog", "step", "stem", "errorbar", "scatter", "bar", "barh", "hist",
    "fill", "fill_between", "fill_betweenx", "axhline", "axvline", "axhspan", "axvspan", "hlines", "vlines",
    "imshow", "pcolor", "pcolormesh", "contour", "contourf", "tricontour", "tricontourf", "tripcolor",
    "triplot", "quiver", "streamplot", "text", "annotate", "boxplot", "violinplot", "add_collection",
    # Axes3D
    "plot3D", "scatter3D", "plot_surface", "plot_wireframe", "plot_trisurf", "add_collection3d", "voxels",
    "contour3D", "contourf3D", "bar3d", "quiver3D",
)
#: Fixed weights of the order-sensitive projection in :func:`fingerprint`.
_WEIGHT_RATE, _WEIGHT_PHASE = 0.7, 0.3

_local = threading.local()
_calls: list[dict] = []


def fingerprint(value):
    """A JSON description of one argument. Numbers, strings, booleans and None as they are;
    arrays (and anything ``np.asarray`` makes numeric: lists, DataArrays) as their shape, the
    count of non-finite entries, min, max, mean and L1 norm of the finite ones, and ``proj``,
    the sum of the entries weighted by cos(0.7 k + 0.3) (k the flat index), which changes when
    any entry or the order changes; string arrays as their strings; other objects by type."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    try:
        arr = np.asarray(value)
    except Exception:  # noqa: BLE001 - an argument numpy cannot hold
        return {"type": type(value).__name__}
    if arr.dtype.kind in "US":
        return {"shape": list(arr.shape), "strings": [str(s) for s in arr.ravel()]}
    if arr.dtype.kind not in "biuf":
        return {"type": type(value).__name__}
    a = arr.astype(np.float64).ravel()
    finite = np.isfinite(a)
    f = a[finite]
    w = np.cos(_WEIGHT_RATE * np.arange(a.size) + _WEIGHT_PHASE)[finite]
    stats = {"min": float(f.min()), "max": float(f.max()), "mean": float(f.mean())} if f.size else {}
    return {"shape": list(arr.shape), "nonfinite": int((~finite).sum()), **stats,
            "l1": float(np.abs(f).sum()), "proj": float((w * f).sum())}


def _figure_of(obj):
    try:
        return obj.get_figure(root=True)
    except TypeError:  # matplotlib < 3.10
        return obj.get_figure()
    except AttributeError:
        return None


def _recorded(name, fn, with_axes):
    @functools.wraps(fn)
    def wrapper(self, *args, **kwargs):
        if getattr(_local, "depth", 0):
            return fn(self, *args, **kwargs)
        fig = _figure_of(self) if with_axes else None
        _calls.append({
            "call": name,
            "figure": id(fig) if fig is not None else None,
            "axes": fig.axes.index(self) if fig is not None and self in fig.axes else None,
            "args": [fingerprint(a) for a in args],
            "kwargs": {k: fingerprint(v) for k, v in sorted(kwargs.items())},
        })
        _local.depth = 1
        try:
            return fn(self, *args, **kwargs)
        finally:
            _local.depth = 0

    return wrapper


def _texts(fig) -> dict:
    axes = []
    for ax in fig.axes:
        legend = ax.get_legend()
        axes.append({
            "title": ax.get_title(),
            "xlabel": ax.get_xlabel(),
            "ylabel": ax.get_ylabel(),
            **({"zlabel": ax.get_zlabel()} if hasattr(ax, "get_zlabel") else {}),
            "legend": [t.get_text() for t in legend.get_texts()] if legend is not None else None,
        })
    suptitle = fig.get_suptitle() if hasattr(fig, "get_suptitle") else ""
    return {"suptitle": suptitle, "axes": axes}


def _record_path(spy_dir: Path, fname) -> Path:
    path = Path(os.path.abspath(fname))
    try:
        rel = path.relative_to(Path.cwd())
    except ValueError:
        rel = Path(path.name)
    return spy_dir / (str(rel) + ".json")


def install(spy_dir) -> None:
    """Wrap matplotlib so that every saved figure leaves its record under ``spy_dir``."""
    spy_dir = Path(spy_dir)
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import collections
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d import art3d
    from mpl_toolkits.mplot3d.axes3d import Axes3D

    for cls in (Axes, Axes3D):
        for name in PLOT_METHODS:
            if name in cls.__dict__:
                setattr(cls, name, _recorded(name, cls.__dict__[name], with_axes=True))
    # (not the line collections: matplotlib builds the 3D axes' own lines from them)
    for cls in (collections.PolyCollection, art3d.Poly3DCollection):
        setattr(cls, "__init__", _recorded(f"{cls.__name__}", cls.__dict__["__init__"], with_axes=False))

    original_savefig = Figure.savefig

    @functools.wraps(original_savefig)
    def savefig(self, fname, *args, **kwargs):
        out = original_savefig(self, fname, *args, **kwargs)
        if isinstance(fname, (str, os.PathLike)):
            mine = [c for c in _calls if c["figure"] in (id(self), None)]
            _calls[:] = [c for c in _calls if c["figure"] not in (id(self), None)]
            record = {"calls": [{k: v for k, v in c.items() if k != "figure"} for c in mine], **_texts(self)}
            path = _record_path(spy_dir, fname)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(record, indent=1, sort_keys=True))
        return out

    Figure.savefig = savefig
