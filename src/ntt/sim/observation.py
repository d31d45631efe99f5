"""One observation path: the data set's sample builder turns the simulated state into the model's
inputs.

A :class:`RouteObserver` holds the route's logged scenario, whose ego track and agent tracks are
replaced by the simulated ones as the simulation writes them (steps up to the current one), and
the builder's per-scenario context (static raster, map index, navigation route with its fixed
noise, the route's junctions), built once from the log. At a re-plan it builds the key frame at
the current step with :func:`ntt.sample.builder.samples_at`, exactly as the data set does: the
raster's agent history, the map elements, the agents, the ego history and the **ego status,
here the car's own odometry** (the simulated track's finite differences; in closed loop it is
not a leak), the navigation path recomputed from the fixed route at the simulated pose, the
decision keys. The sensor noise is seeded by (data seed, route index, step), as the data set's.

What the builder derives from the **ground-truth future** has no meaning in closed loop and is
replaced: ``ego_future`` / ``agent_future`` are zeros with all-False masks (nothing may read
them), ``turning`` is False, and ``command`` (read by the command-conditioned planners) comes
from the route instead (:func:`route_command`: the ``+-2 m`` rule applied to the expert's route
polyline at the distance the current speed covers in 3 s).
"""

from __future__ import annotations

import numpy as np

from ntt.frames import FUTURE_FRAMES, KEYFRAME_DT, to_ego
from ntt.geometry import interpolate_at, point_to_polyline
from ntt.sample.builder import ScenarioContext, samples_at
from ntt.sample.config import SampleConfig
from ntt.sample.decision import route_positions
from ntt.sample.labels import command_from_future
from ntt.scenario.schema import EgoTrack, Scenario, Tracks

# the sample keys derived from the ground-truth future, replaced in closed loop
FUTURE_KEYS = ("ego_future", "ego_future_mask", "agent_future", "agent_future_mask", "turning", "command")
MIN_LOOKAHEAD_M = 1.0  # route_command looks at least this far ahead (m)


def route_command(route_xy: np.ndarray, origin: np.ndarray, yaw: float, speed: float) -> int:
    """The command from the route (derived from the route, not from a future): the +-2 m rule of
    :func:`ntt.sample.labels.command_from_future` on the point of the route polyline
    ``route_xy`` (R, 2) that lies ``max(speed, 0) * 3 s`` (at least :data:`MIN_LOOKAHEAD_M`)
    past the pose's projection onto it, in the pose's ego frame."""
    here = point_to_polyline(np.asarray(origin, dtype=np.float64), route_xy)[1]
    ahead = here + max(speed * FUTURE_FRAMES * KEYFRAME_DT, MIN_LOOKAHEAD_M)
    end = to_ego(interpolate_at(route_xy, np.array([ahead])), origin, yaw)
    return command_from_future(np.repeat(end, FUTURE_FRAMES, axis=0))


class RouteObserver:
    """The model's inputs on one simulated route (see the module docstring).

    Args:
        log: the route's logged scenario (its ego track and agents are copied, never changed).
        agents: the traffic's tracks (A, T) that the simulation writes (read at steps <= now).
        cfg: the data set's SampleConfig.  scenario_index, seed: the data set's seeding of the
        route's samples (route index, data seed).  cover_margin: see :class:`ScenarioContext`.
    """

    def __init__(
        self,
        log: Scenario,
        agents: Tracks,
        cfg: SampleConfig,
        scenario_index: int,
        seed: int,
        cover_margin: float,
    ):
        self.cfg, self.scenario_index, self.seed = cfg, scenario_index, seed
        self.ctx = ScenarioContext.build(log, cfg, scenario_index, seed, cover_margin)
        ego = log.ego
        self.ego = EgoTrack(ego.xy.copy(), ego.yaw.copy(), ego.vel.copy(), ego.length, ego.width)
        self.scenario = Scenario(
            log.scenario_id, log.source, log.dt, log.map, agents, self.ego, log.route, dict(log.meta)
        )
        self.nav_at: int | None = None

    def swap_exit(self, step: int, seed: int) -> bool:
        """The closed-loop exit swap: from now on the navigation path is that of the route through
        another legal exit of the first junction ahead (with two or more exits) of the ego at
        ``step``, drawn from (``seed``, route index) among its other exits; the same road-level
        path and noise up to the junction (:mod:`ntt.sample.decision`, ``exit_nav``). The route
        the drive is scored against is unchanged. False (nothing swapped) where the route has no
        such junction ahead."""
        dec = self.ctx.decision
        here = route_positions(dec.poly, self.ego.xy[step][None], self.ego.yaw[step : step + 1])[0]
        for j, junction in enumerate(dec.junctions):
            exits = dec.exits(j) if junction.entry_s > here and len(junction.exits) >= 2 else None
            if exits is not None and len(exits.navs) >= 2:
                pick = 1 + int(
                    np.random.default_rng([seed, self.scenario_index]).integers(len(exits.navs) - 1)
                )
                self.ctx.nav, self.nav_at = exits.navs[pick], None
                return True
        return False

    def write_ego(self, step: int, xy: np.ndarray, yaw: float, speed: float) -> None:
        """The simulated ego at ``step``: box centre (2,) m, yaw rad, speed m/s along the heading."""
        self.ego.xy[step] = xy
        self.ego.yaw[step] = yaw
        self.ego.vel[step] = speed * np.array([np.cos(yaw), np.sin(yaw)])

    def observe(self, step: int) -> dict[str, np.ndarray]:
        """The Sample at ``step`` from the simulated state (GT-future keys replaced, see above)."""
        sample = self._built(step)
        sample["ego_future"] = np.zeros_like(sample["ego_future"])
        sample["ego_future_mask"] = np.zeros_like(sample["ego_future_mask"])
        sample["agent_future"] = np.zeros_like(sample["agent_future"])
        sample["agent_future_mask"] = np.zeros_like(sample["agent_future_mask"])
        sample["turning"] = np.array(False)
        speed = float(np.linalg.norm(self.ego.vel[step]))
        command = route_command(
            self.scenario.route.polyline, self.ego.xy[step], float(self.ego.yaw[step]), speed
        )
        sample["command"] = np.array(command, dtype=np.int64)  # derived from the route
        return sample

    def _built(self, step: int) -> dict[str, np.ndarray]:
        """The builder's Sample at ``step``, every key as the data set computes it."""
        samples, self.nav_at = samples_at(
            self.scenario,
            self.ctx,
            self.cfg,
            np.array([step], dtype=np.int64),
            self.scenario_index,
            self.seed,
            self.nav_at,
        )
        return samples[0]
