name: people_room
description: the paper room with a moving circle and two social-force walkers (seeded-log test)
map: paper_room
start: [1.0, 4.0, 0.0]
goal: [8.5, 3.2]
obstacles:
  - circle: {center: [4.39, 5.21], radius: 0.3}
  - circle: {center: [6.0, 2.0], radius: 0.25, velocity: [0.0, 0.2]}
people:
  walkers:
    - {start: [7.5, 1.5], waypoints: [[2.0, 1.5], [7.5, 1.5]], speed: 0.8}
    - {start: [3.0, 6.0], waypoints: [[8.0, 6.0]], speed: 1.0}
user: {type: autonomous}
coordinator: {type: qp, stop_rule: none, barrier_gain: 1.5, speed_limits: true, c_min: 0.01, map: true}
navigation: {clearance_weight: 2.0, clearance_distance: 0.8}
tick: 0.05
duration: 30
seed: 0
