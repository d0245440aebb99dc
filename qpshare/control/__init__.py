"""What runs on the chair each tick: the tick, its rows, the coordinators and their solvers.

Nothing here imports the simulator, the planner's grid code, the applications or matplotlib;
the layering test in ``tests/test_layout.py`` keeps it so.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from qpshare._exports import lazy_exports

_NAMES = {
    "AccelerationLimits": ".constraints",
    "Agent": ".tick",
    "angle_between": ".constraints",
    "apply_limits": ".chair",
    "available_backends": ".solvers",
    "Backend": ".solvers",
    "barrier_rows": ".constraints",
    "BarrierBehaviour": ".barrier",
    "build_tick": ".builder",
    "ChairParams": ".chair",
    "ChairState": ".chair",
    "certify": ".solvers",
    "check_answer": ".solvers",
    "fault_decision": ".tick",
    "Constraint": ".constraints",
    "Coordinator": ".coordinators",
    "CorridorCentering": ".behaviours",
    "Decision": ".tick",
    "DEFAULT_BACKEND": ".solvers",
    "DEFAULT_C_MIN": ".constraints",
    "DEFAULT_SLACK_WEIGHT": ".constraints",
    "DistanceBand": ".behaviours",
    "fit_walls": ".behaviours",
    "Formation": ".behaviours",
    "GoalConstraint": ".constraints",
    "HalfSpaces": ".constraints",
    "integrate": ".chair",
    "J": ".chair",
    "J_inv": ".chair",
    "make_backend": ".solvers",
    "Mode": ".tick",
    "nu_band": ".constraints",
    "MotionTracker": ".tracking",
    "ObstacleConstraint": ".constraints",
    "PaperCoordinator": ".coordinators",
    "PassThroughCoordinator": ".coordinators_passthrough",
    "QPCoordinator": ".coordinators",
    "QPProblem": ".coordinators",
    "QPResult": ".solvers",
    "ReturnMemory": ".memory",
    "read_scans": ".sensing",
    "Scan": ".scan",
    "SensorPolicy": ".sensing",
    "SlackQP": ".solvers",
    "SlackResult": ".solvers",
    "SolverInfo": ".tick",
    "SpeedLimits": ".constraints",
    "stick_to_velocity": ".builder",
    "SymbolicConstraint": ".symbolic",
    "Tick": ".tick",
    "unknown_rows": ".coordinators",
    "Walls": ".behaviours",
}

__all__ = [
    "DEFAULT_BACKEND",
    "DEFAULT_C_MIN",
    "DEFAULT_SLACK_WEIGHT",
    "AccelerationLimits",
    "Agent",
    "Backend",
    "BarrierBehaviour",
    "ChairParams",
    "ChairState",
    "Constraint",
    "Coordinator",
    "CorridorCentering",
    "Decision",
    "DistanceBand",
    "Formation",
    "GoalConstraint",
    "HalfSpaces",
    "J",
    "J_inv",
    "Mode",
    "MotionTracker",
    "ObstacleConstraint",
    "PaperCoordinator",
    "PassThroughCoordinator",
    "QPCoordinator",
    "QPProblem",
    "QPResult",
    "ReturnMemory",
    "Scan",
    "SensorPolicy",
    "SlackQP",
    "SlackResult",
    "SolverInfo",
    "SpeedLimits",
    "SymbolicConstraint",
    "Tick",
    "Walls",
    "angle_between",
    "apply_limits",
    "available_backends",
    "barrier_rows",
    "build_tick",
    "certify",
    "check_answer",
    "fault_decision",
    "fit_walls",
    "integrate",
    "make_backend",
    "nu_band",
    "read_scans",
    "stick_to_velocity",
    "unknown_rows",
]
__getattr__, __dir__ = lazy_exports(__name__, _NAMES)

if TYPE_CHECKING:
    from qpshare.control.barrier import BarrierBehaviour
    from qpshare.control.behaviours import (
        CorridorCentering,
        DistanceBand,
        Formation,
        Walls,
        fit_walls,
    )
    from qpshare.control.builder import build_tick, stick_to_velocity
    from qpshare.control.chair import ChairParams, ChairState, J, J_inv, apply_limits, integrate
    from qpshare.control.constraints import (
        DEFAULT_C_MIN,
        DEFAULT_SLACK_WEIGHT,
        AccelerationLimits,
        Constraint,
        GoalConstraint,
        HalfSpaces,
        ObstacleConstraint,
        SpeedLimits,
        angle_between,
        barrier_rows,
        nu_band,
    )
    from qpshare.control.coordinators import (
        Coordinator,
        PaperCoordinator,
        QPCoordinator,
        QPProblem,
        unknown_rows,
    )
    from qpshare.control.coordinators_passthrough import PassThroughCoordinator
    from qpshare.control.memory import ReturnMemory
    from qpshare.control.scan import Scan
    from qpshare.control.sensing import SensorPolicy, read_scans
    from qpshare.control.solvers import (
        DEFAULT_BACKEND,
        Backend,
        QPResult,
        SlackQP,
        SlackResult,
        available_backends,
        certify,
        check_answer,
        make_backend,
    )
    from qpshare.control.symbolic import SymbolicConstraint
    from qpshare.control.tick import Agent, Decision, Mode, SolverInfo, Tick, fault_decision
    from qpshare.control.tracking import MotionTracker
