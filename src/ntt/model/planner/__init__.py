"""The planners: NTT, its ablations (no target, tgt+emb, tgt+cmd), the VAD baseline and the
reference baselines (constant velocity, navigation following, AD-MLP on ego status: LEAK).

Every planner is called as ``planner(scene: dict, batch: dict) -> dict`` with at least ``plan``
(B, k, 2) absolute waypoints in the ego frame at t0 (meters).
"""

from ntt.model.planner.base import PlannerBase
from ntt.model.planner.candidates import CandidateConfig, TargetCandidateSampler, nearest_candidate
from ntt.model.planner.completion import CompletionHead
from ntt.model.planner.const_vel import ConstVelPlanner
from ntt.model.planner.ego_mlp import EgoMLPPlanner
from ntt.model.planner.frozen import FrozenTargetPlanner
from ntt.model.planner.nav_follow import NavFollowPlanner, nav_follow_plan
from ntt.model.planner.navigation_encoder import NavigationEncoder, navigation_node_features
from ntt.model.planner.no_target import NoTargetPlanner
from ntt.model.planner.ntt import NTTPlanner, TargetPlanner
from ntt.model.planner.target_cmd import TargetCmdPlanner
from ntt.model.planner.target_emb import TargetEmbPlanner
from ntt.model.planner.target_head import TargetHead
from ntt.model.planner.vad import VADPlanner

__all__ = [
    "CandidateConfig",
    "CompletionHead",
    "ConstVelPlanner",
    "EgoMLPPlanner",
    "FrozenTargetPlanner",
    "NavFollowPlanner",
    "NavigationEncoder",
    "NoTargetPlanner",
    "NTTPlanner",
    "PlannerBase",
    "TargetCandidateSampler",
    "TargetCmdPlanner",
    "TargetEmbPlanner",
    "TargetHead",
    "TargetPlanner",
    "VADPlanner",
    "nav_follow_plan",
    "nearest_candidate",
    "navigation_node_features",
]
