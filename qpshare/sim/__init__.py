"""The stand-in world.

True geometry, simulated sensors, user models, the simulator, fleets and scenario files.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from qpshare._exports import lazy_exports

_NAMES = {
    "Autonomous": ".users",
    "band_summary": ".groups",
    "BUILTIN_SCENARIOS": ".scenarios",
    "Careless": ".users",
    "cast": ".sensors",
    "ChairSpec": ".fleet",
    "Circle": ".world",
    "Companion": ".fleet",
    "companion_distance": ".groups",
    "COMPANION_MAPS": ".groups",
    "CompanionSetting": ".groups",
    "Consistent": ".users",
    "ConstantVelocity": ".world",
    "Crowd": ".people",
    "COORDINATORS": ".scenarios",
    "doorway_formation": ".groups",
    "Episode": ".episode",
    "Fleet": ".fleet",
    "FleetEpisode": ".fleet",
    "follow_companion": ".groups",
    "GoalDirected": ".users",
    "GROUP_SCENARIOS": ".groups",
    "GroupScenario": ".groups",
    "IRSensors": ".sensors",
    "Laser": ".sensors",
    "load_scenario": ".scenarios",
    "LOG_COLUMNS": ".episode",
    "make_coordinator": ".scenarios",
    "Motion": ".world",
    "Noisy": ".users",
    "Observation": ".users",
    "Person": ".people",
    "Polygon": ".world",
    "resolve_shared_map": ".scenarios",
    "Scenario": ".scenarios",
    "Scripted": ".users",
    "Simulator": ".simulator",
    "DEFAULT_STALL_TIME": ".simulator",
    "slot_error": ".groups",
    "Snapshot": ".world",
    "SocialForce": ".people",
    "Static": ".world",
    "Tracked": ".world",
    "Tremor": ".users",
    "User": ".users",
    "walking_path": ".groups",
    "Waypoints": ".world",
    "World": ".world",
}

__all__ = [
    "BUILTIN_SCENARIOS",
    "COMPANION_MAPS",
    "COORDINATORS",
    "DEFAULT_STALL_TIME",
    "GROUP_SCENARIOS",
    "LOG_COLUMNS",
    "Autonomous",
    "Careless",
    "ChairSpec",
    "Circle",
    "Companion",
    "CompanionSetting",
    "Consistent",
    "ConstantVelocity",
    "Crowd",
    "Episode",
    "Fleet",
    "FleetEpisode",
    "GoalDirected",
    "GroupScenario",
    "IRSensors",
    "Laser",
    "Motion",
    "Noisy",
    "Observation",
    "Person",
    "Polygon",
    "Scenario",
    "Scripted",
    "Simulator",
    "Snapshot",
    "SocialForce",
    "Static",
    "Tracked",
    "Tremor",
    "User",
    "Waypoints",
    "World",
    "band_summary",
    "cast",
    "companion_distance",
    "doorway_formation",
    "follow_companion",
    "load_scenario",
    "make_coordinator",
    "resolve_shared_map",
    "slot_error",
    "walking_path",
]
__getattr__, __dir__ = lazy_exports(__name__, _NAMES)

if TYPE_CHECKING:
    from qpshare.sim.episode import LOG_COLUMNS, Episode
    from qpshare.sim.fleet import ChairSpec, Companion, Fleet, FleetEpisode
    from qpshare.sim.groups import (
        COMPANION_MAPS,
        GROUP_SCENARIOS,
        CompanionSetting,
        GroupScenario,
        band_summary,
        companion_distance,
        doorway_formation,
        follow_companion,
        slot_error,
        walking_path,
    )
    from qpshare.sim.people import Crowd, Person, SocialForce
    from qpshare.sim.scenarios import (
        BUILTIN_SCENARIOS,
        COORDINATORS,
        Scenario,
        load_scenario,
        make_coordinator,
        resolve_shared_map,
    )
    from qpshare.sim.sensors import IRSensors, Laser, cast
    from qpshare.sim.simulator import DEFAULT_STALL_TIME, Simulator
    from qpshare.sim.users import (
        Autonomous,
        Careless,
        Consistent,
        GoalDirected,
        Noisy,
        Observation,
        Scripted,
        Tremor,
        User,
    )
    from qpshare.sim.world import (
        Circle,
        ConstantVelocity,
        Motion,
        Polygon,
        Snapshot,
        Static,
        Tracked,
        Waypoints,
        World,
    )
