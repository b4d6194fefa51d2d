convention: fanuc_wpr
poses:
  - x: 500
    y: 0
    z: 300
    w: 180
    p: 0
    r: 90
