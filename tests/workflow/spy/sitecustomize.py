# Loaded by every Python process that has this folder on PYTHONPATH (the per-rule workflow tests
# put it there for Snakemake and its script jobs). With VESIFLOW_FIGURE_SPY set it records what
# each saved matplotlib figure plotted (figure_spy.py); without it, it does nothing.
import os

if os.environ.get("VESIFLOW_FIGURE_SPY"):
    import figure_spy

    figure_spy.install(os.environ["VESIFLOW_FIGURE_SPY"])
