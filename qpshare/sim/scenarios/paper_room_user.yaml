name: paper_room_user
description: >
  Fig. 8 (right) of the paper: semi-autonomous run. The chair starts on the plan (a), the user
  joins in with input consistent with the plan (b), and obstacle avoidance takes over near an
  unmodelled obstacle (c).
map: paper_room
start: [1.0, 4.0, 0.0]
goal: [8.5, 3.2]
obstacles:
  - circle: {center: [7.2, 5.2], radius: 0.3}
user: {type: consistent, start: 2.0, stop: 7.0, angle: 30.0, gain: 0.7}
coordinator: {type: qp, stop_rule: none, barrier_gain: 1.5, speed_limits: true, c_min: 0.01, map: true}
navigation: {clearance_weight: 2.0, clearance_distance: 0.8}
tick: 0.05
duration: 60
seed: 0
