name: willow_corridor
description: >
  A real map: along a corridor of the Willow Garage building (ROS navigation_stage tutorial)
  into a room, past a bin and a person walking the other way.
map: shared:willow_full_navtut/willow-full.yaml
start: [22.0, 20.5, 0.0]
goal: [41.15, 20.95]
obstacles:
  - circle: {center: [30.0, 20.4], radius: 0.2}
  - circle: {center: [40.0, 21.55], radius: 0.25, velocity: [-0.4, 0.0]}
user: {type: autonomous}
coordinator: {type: qp, stop_rule: none, barrier_gain: 1.5, speed_limits: true, c_min: 0.01, map: true}
navigation: {clearance_weight: 2.0, clearance_distance: 0.8}
tick: 0.05
duration: 90
seed: 0
