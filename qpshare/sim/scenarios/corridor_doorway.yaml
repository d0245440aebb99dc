name: corridor_doorway
description: >
  Down a 1.8 m corridor and through a 0.9 m doorway while a person crosses the corridor.
map: corridor_doorway
start: [1.0, 2.9, 0.0]
goal: [10.5, 3.0]
obstacles:
  - circle: {center: [5.5, 2.25], radius: 0.22, waypoints: [[0.0, 1.35]], speed: 0.5, start_time: 2.0}
user: {type: autonomous}
coordinator: {type: qp, stop_rule: none, barrier_gain: 1.5, speed_limits: true, c_min: 0.01, map: true}
navigation: {clearance_weight: 2.0, clearance_distance: 0.8}
tick: 0.05
duration: 60
seed: 0
