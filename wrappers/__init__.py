from wrappers import highway  # noqa: F401  (registers cba/PaperHighway-v0)
from wrappers import replay  # noqa: E402
from wrappers.autonomy import STEP_SOURCES, ConfidenceBasedAutonomy  # noqa: E402
from wrappers.replay import Replay, ReplayResult, ReplayStep, check_recording, resume  # noqa: E402
from wrappers.teachers import (HighwayLaneExpert, ReplayTeacher, ScriptedTeacher, Teacher,  # noqa: E402
                               cartpole_expert, mountaincar_expert)

__all__ = ["ConfidenceBasedAutonomy", "STEP_SOURCES", "Teacher", "ScriptedTeacher", "ReplayTeacher",
           "HighwayLaneExpert", "cartpole_expert", "mountaincar_expert", "replay", "Replay", "ReplayStep",
           "ReplayResult", "check_recording", "resume", "highway"]
