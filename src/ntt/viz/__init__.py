"""BEV pictures (matplotlib, Agg backend)."""

from ntt.viz.sample import render_sample

__all__ = ["render_sample"]
