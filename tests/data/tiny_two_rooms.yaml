name: tiny_two_rooms
description: Two 3 m x 4 m rooms joined by a 1 m doorway; a desk, a shelf, four objects.
size: [6, 4]
walls:
  - {from: [0.1, 0.1], to: [5.9, 0.1], thickness_m: 0.2}
  - {from: [5.9, 0.1], to: [5.9, 3.9], thickness_m: 0.2}
  - {from: [5.9, 3.9], to: [0.1, 3.9], thickness_m: 0.2}
  - {from: [0.1, 3.9], to: [0.1, 0.1], thickness_m: 0.2}
  - {from: [3, 0.2], to: [3, 3.8]}
doorways:
  - {center: [3, 2.0], width_m: 1.0}
furniture:
  - {name: desk1, kind: desk, center: [1.2, 3.43], size: [1.4, 0.7], height_m: 0.75, yaw_deg: 0}
  - {name: shelf1, kind: shelf, center: [5.605, 1.4], size: [0.9, 0.35], height_m: 1.5, yaw_deg: -90, levels_m: [0.1, 0.5, 0.9]}
objects:
  - {kind: phone, on: desk1, position: [0.9, 3.4]}
  - {kind: cup, on: desk1, position: [1.6, 3.5]}
  - {kind: book, on: shelf1, level: 1, position: [5.6, 1.4]}
  - {kind: box, z_m: 0, position: [4.5, 3.5], size: [0.4, 0.3, 0.3]}
start: {x_m: 1.5, y_m: 1.5, theta_deg: 0}
