"""The names and sizes every layer shares, written once: map classes, agent classes, the driving
commands and the ego box.

The ground floor beside :mod:`ntt.frames` (it imports nothing from ``ntt``): data, sample,
model, losses, metrics, evaluation and viz import these names from here, never from each other.
The integer values are part of the stored data (``Sample.map_class``, ``Sample.agent_class``,
``Sample.command``) and of trained models (class logits, command embeddings): changing one
changes the meaning of every data set and checkpoint written before.
"""

from __future__ import annotations

# Map classes (Sample.map_class; the map decoder's class logits, no-object last).
MAP_CLASSES = ("divider", "boundary", "crossing", "centerline")
DIVIDER, BOUNDARY, CROSSING, CENTERLINE = range(len(MAP_CLASSES))

# Agent classes (Scenario.agents.cls, Sample.agent_class; the agent decoder's class logits, no-object last).
AGENT_CLASSES = ("vehicle", "pedestrian", "cyclist", "obstacle")
VEHICLE, PEDESTRIAN, CYCLIST, OBSTACLE = range(len(AGENT_CLASSES))

# Driving commands (Sample.command, LEAK: from the GT future, see ntt.sample.labels; the
# command-conditioned planners' embeddings and plan modes are indexed by them).
COMMANDS = ("right", "left", "straight")
RIGHT, LEFT, STRAIGHT = range(len(COMMANDS))


def command_name(command: int) -> str:
    """The name of a command value (``"?"`` for a value outside :data:`COMMANDS`)."""
    return COMMANDS[command] if 0 <= command < len(COMMANDS) else "?"


# Where a drive's route comes from (Route.source, Sample.route_source): planned = the procedural expert's
# route plan, known before it drives; logged = the ego's own drive, start to end (ScenarioNet, nuScenes by
# default: derived from the whole logged drive, so its exits are the ones the ego took); can_bus = the
# nuScenes CAN bus baseline route; latlon = a route given in latitude / longitude (a map app's).
ROUTE_SOURCES = ("planned", "logged", "can_bus", "latlon")

# Box heights (m) per agent class (AGENT_CLASSES order), for what draws or writes 3-D boxes: the camera
# renderer's cuboids, the synthetic nuScenes annotations.
AGENT_HEIGHTS = (1.7, 1.75, 1.1, 1.0)

# The ego box (m): the nuScenes ego vehicle, length x width.
EGO_LENGTH, EGO_WIDTH = 4.084, 1.85
