convention: matrix
poses:
  - matrix: [0, -1, 0, 10,  1, 0, 0, 20,  0, 0, 1, 30,  0, 0, 0, 1]
---
convention: rotation_vector
poses: [{x: 0, y: 0, z: 0, rx: 0.1, ry: 0.2, rz: 3.1}]
