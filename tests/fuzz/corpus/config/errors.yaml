calibration: calib.yaml
modbus:
  port: 70000
  allow: [10.0.0.5/8]
recipes:
  - number: 1
  - number: 1
unknown_key: &a [*a]
