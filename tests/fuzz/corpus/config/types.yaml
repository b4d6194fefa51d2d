calibration: "x\u00e9"
cameras: !!map {driver: aravis, left: {id: "?"}}
pipeline:
  detection:
    mser_min_area: 1e400
