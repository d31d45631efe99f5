"""The scenario layer: the Scenario schema, its sources (the procedural world, ScenarioNet), validation
and the lane graph. Below :mod:`ntt.sample`; imports nothing above it."""
