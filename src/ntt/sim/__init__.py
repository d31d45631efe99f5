"""Closed-loop driving on the procedural world: ``ntt-sim`` (see docs/simulation.md)."""
