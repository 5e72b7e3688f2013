"""Scripted bimanual experts (transfer, insertion): mocap waypoints -> joint commands -> joint-sim replay."""

from acorn.expert.mocap import MocapAloha
from acorn.expert.planner import ExpertPlan, plan_episode, plan_from_object_pose
from acorn.expert.policy import ExpertPolicy
from acorn.expert.replay import Replay, replay_plan

#: The expert as a policy under the name the policy loader uses.
ScriptedExpert = ExpertPolicy

__all__ = [
    "ExpertPlan",
    "ExpertPolicy",
    "MocapAloha",
    "Replay",
    "ScriptedExpert",
    "plan_episode",
    "plan_from_object_pose",
    "replay_plan",
]
