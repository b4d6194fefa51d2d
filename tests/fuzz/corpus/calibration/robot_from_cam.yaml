%YAML:1.0
---
robot_from_cam: !!opencv-matrix
   rows: 4
   cols: 4
   dt: d
   data: [ 0., -1., 0., 612.5, -1., 0., 0., 40.25, 0., 0., -1., 1650., 0., 0., 0., 1. ]
units: mm
poses_used: 12
residual_translation_rms_mm: 0.41
method: "opencv calibrateRobotWorldHandEye SHAH"
