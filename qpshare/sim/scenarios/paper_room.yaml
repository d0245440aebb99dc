name: paper_room
description: >
  Fig. 8 (left) of the paper: the chair drives autonomously across the built-in room to a goal
  beyond the doorway; an obstacle that the map does not know stands on the planned path.
map: paper_room
start: [1.0, 4.0, 0.0]
goal: [8.5, 3.2]
obstacles:
  - circle: {center: [4.39, 5.21], radius: 0.3}
user: {type: autonomous}
coordinator: {type: qp, stop_rule: none, barrier_gain: 1.5, speed_limits: true, c_min: 0.01, map: true}
navigation: {clearance_weight: 2.0, clearance_distance: 0.8}
tick: 0.05
duration: 60
seed: 0
