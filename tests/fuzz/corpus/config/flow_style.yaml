{calibration: c.yaml, cameras: {driver: files, directory: rec, loop: false, frame_period_ms: 50},
 pipeline: {method: paper, threads: 1, up_axis: [0, 0, -1]},
 recipes: [{number: 2, name: b, pipeline: {method: fast}}, {number: 3}],
 modbus: {listen: 10.0.0.1, port: 0, word_order: little, rotation: quaternion, unit_id: 7,
          allow: [10.0.0.0/8, 127.0.0.1], readonly_allow: [], max_clients: 1, idle_timeout_s: 0}}
