convention: kuka_abc   # kuka_abc | fanuc_wpr | quaternion | rotation_vector | matrix
units: mm
poses:
  - {x: 612.4, y: -35.0, z: 402.8, a: 12.5, b: -3.0, c: 178.2}
  - {x: 640.0, y: 10.2, z: 380.0, a: -20.0, b: 15.0, c: 170.0}
  - matrix: [1, 0, 0, 600,  0, -1, 0, 0,  0, 0, -1, 400,  0, 0, 0, 1]
