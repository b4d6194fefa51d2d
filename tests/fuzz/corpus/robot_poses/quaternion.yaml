convention: quaternion
poses:
  - {x: 1, y: 2, z: 3, qw: 0.7071, qx: 0.7071, qy: 0, qz: 0}
  - {x: 1, y: 2, z: 3, qw: 1, qx: 0, qy: 0, qz: 0}
