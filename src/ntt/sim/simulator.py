"""The closed-loop simulation: every route steps in lockstep at 0.1 s, and the planner runs once
per re-plan on the batch of all routes.

Per step t of the route (from :attr:`SimConfig.start_step`, the expert's logged state there):

1. at a re-plan (every ``replan_s``): each route's observation at t (:mod:`ntt.sim.observation`),
   collated into one batch (its navigation path perturbed where a test-time error is asked for:
   :func:`route_perturbed`); the driver's plans (R, 6, 2); each becomes a reference trajectory
   starting at the current simulated state (:func:`ntt.sim.reference.reference_from_plan`);
2. the tracker steps the ego along its reference to t + 1 (:mod:`ntt.sim.tracker`, a kinematic
   bicycle: :mod:`ntt.sim.vehicle`);
3. each route's traffic writes its agents at t + 1, given the ego at t (:mod:`ntt.sim.traffic`).

The result per route is a :class:`~ntt.sim.metrics.drive.Drive` (the simulated ego, the agents and
the expert's log over the route's steps) for the scores of :mod:`ntt.sim.metrics`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from torch import Tensor

from ntt.data.dataset import collate_samples
from ntt.frames import SIM_DT, wrap_angle
from ntt.planning.nav_perturb import NavPerturbation, perturb_batch
from ntt.sample.config import SampleConfig
from ntt.scenario.schema import Tracks
from ntt.sim.config import SimConfig
from ntt.sim.drivers import Driver, Plans
from ntt.sim.metrics.drive import Drive
from ntt.sim.observation import RouteObserver
from ntt.sim.reference import reference_from_plan
from ntt.sim.routes import SimRoute
from ntt.sim.tracker import TRACKERS
from ntt.sim.traffic import TRAFFIC, EgoBox
from ntt.sim.vehicle import BicycleParams, VehicleState

MIN_CURVATURE_SPEED = 0.5  # below this (m/s) the start state's steering angle is 0


@dataclass
class SimOutput:
    """The drives of a run (route order) and its cost."""

    drives: list[Drive]
    plans: list[Plans]  # per re-plan, in the ego frame of each route's pose there
    seconds: float  # wall time of the simulation (observations, planner, tracker, traffic)
    planner_seconds: float  # of which in the driver
    swapped: list[bool]  # per route: its navigation path leads through another exit (the exit swap)

    @property
    def simulated_s(self) -> float:
        """Simulated seconds of all routes together."""
        return sum((len(d.ego_xy) - 1) * d.dt for d in self.drives)


def _slice(tracks: Tracks, first: int, last: int) -> Tracks:
    s = slice(first, last + 1)
    return Tracks(
        tracks.xy[:, s].copy(),
        tracks.yaw[:, s].copy(),
        tracks.vel[:, s].copy(),
        tracks.length,
        tracks.width,
        tracks.cls,
        tracks.valid[:, s].copy(),
        list(tracks.ids),
    )


def start_state(routes: Sequence[SimRoute], step: int, params: BicycleParams) -> VehicleState:
    """The expert's logged state at ``step`` of every route: box centre, yaw, speed along the
    heading, and the steering angle of the logged path's curvature there (yaw rate / speed over the
    last step), so that a route starting in a curve does not start with the wheel straight."""
    xy = np.stack([r.log.ego.xy[step] for r in routes]).astype(np.float64)
    yaw = np.array([r.log.ego.yaw[step] for r in routes], dtype=np.float64)
    vel = np.stack([r.log.ego.vel[step] for r in routes])
    speed = np.maximum((vel * np.stack([np.cos(yaw), np.sin(yaw)], 1)).sum(1), 0.0)
    before = np.array([r.log.ego.yaw[step - 1] for r in routes], dtype=np.float64)
    yaw_rate = wrap_angle(yaw - before) / SIM_DT
    curvature = np.where(speed > MIN_CURVATURE_SPEED, yaw_rate / np.maximum(speed, MIN_CURVATURE_SPEED), 0.0)
    steer = np.clip(np.arctan(params.wheelbase * curvature), -params.max_steer, params.max_steer)
    return VehicleState.from_poses(xy, yaw, speed, steer=steer)


def route_perturbed(batch: dict[str, Tensor], p: NavPerturbation | None) -> dict[str, Tensor]:
    """The batch with its ``nav_path`` perturbed by ``p``'s path errors
    (:func:`ntt.planning.nav_perturb.perturb_batch`; its exit swap is the route's, made once:
    :meth:`RouteObserver.swap_exit`), their random choices (the side of a lateral bias, the dropped
    points) drawn once per route: from ``meta`` with its step set to 0, so a route keeps one error
    for the whole drive."""
    if p is None or not p.moves_path:
        return batch
    keyed = batch["meta"].clone()
    keyed[:, 1] = 0
    path_only = dataclasses.replace(p, exit_swap=False)
    return {**perturb_batch({**batch, "meta": keyed}, path_only), "meta": batch["meta"]}


def simulate(
    routes: Sequence[SimRoute],
    driver: Driver,
    sim: SimConfig,
    sample_cfg: SampleConfig,
    params: BicycleParams | None = None,
    progress: bool = True,
    perturbation: NavPerturbation | None = None,
) -> SimOutput:
    """Drive every route with ``driver`` (see the module docstring); ``perturbation``: a test-time
    error of the navigation path the driver is given (the route to follow and its scores keep the
    true one; its exit swap: the path through another exit of the route's first junction, for the
    whole drive, on the routes that have one: ``SimOutput.swapped``)."""
    params = params or BicycleParams()
    first, n = sim.start_step, sim.route_steps
    traffic = [TRAFFIC[sim.traffic](r.log.agents, r.log.map, first) for r in routes]
    observers = [
        RouteObserver(r.log, t.tracks, sample_cfg, r.job.index, r.job.seed, sim.cover_margin)
        for r, t in zip(routes, traffic, strict=True)
    ]
    tracker = TRACKERS[sim.tracker](params)
    state = start_state(routes, first, params)
    swap = perturbation is not None and perturbation.exit_swap
    swapped = [bool(swap and obs.swap_exit(first, perturbation.seed)) for obs in observers]
    plans, planner_s, start = [], 0.0, time.perf_counter()
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, disable=not progress) as bar:
        task = bar.add_task(f"ntt-sim {driver.name} ({len(routes)} routes)", total=n)
        for k in range(n):
            t = first + k
            if k % sim.replan_steps == 0:
                batch = route_perturbed(collate_samples([o.observe(t) for o in observers]), perturbation)
                tick = time.perf_counter()
                made = driver.plan(batch, t, observers)
                planner_s += time.perf_counter() - tick
                plans.append(made)
                reference, elapsed = reference_from_plan(state, made.plan, params=params), 0.0
            for i, (obs, tr) in enumerate(zip(observers, traffic, strict=True)):
                ego = EgoBox(obs.ego.xy[t].copy(), float(obs.ego.yaw[t]), float(state.speed[i]))
                tr.step(t, ego)
            state = tracker.step(state, reference, elapsed, SIM_DT)
            elapsed += SIM_DT
            for i, obs in enumerate(observers):
                obs.write_ego(t + 1, state.xy[i], float(state.yaw[i]), float(state.speed[i]))
            bar.advance(task)
    last = first + n
    drives = [
        Drive(
            ego_xy=obs.ego.xy[first : last + 1].copy(),
            ego_yaw=obs.ego.yaw[first : last + 1].copy(),
            ego_speed=np.linalg.norm(obs.ego.vel[first : last + 1], axis=1),
            agents=_slice(tr.tracks, first, last),
            map=r.log.map,
            route=r.log.route,
            expert_xy=r.log.ego.xy[first : last + 1].copy(),
            expert_yaw=r.log.ego.yaw[first : last + 1].copy(),
            dt=SIM_DT,
        )
        for r, obs, tr in zip(routes, observers, traffic, strict=True)
    ]
    return SimOutput(drives, plans, time.perf_counter() - start, planner_s, swapped)
