#!/usr/bin/python3
# SPDX-License-Identifier: Apache-2.0
# An independent PLC for the integration tests: Debian's pymodbus runs one LOCATE handshake
# (write 0..2, poll done_id, read the block) and prints registers 100..157 as JSON.
import json
import sys
import time

from pymodbus.client import ModbusTcpClient

host, port, request_id = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
client = ModbusTcpClient(host, port=port)
if not client.connect():
    sys.exit("cannot connect")
client.write_registers(0, [1, 0, request_id], slave=1)
deadline = time.time() + 60
done = None
while time.time() < deadline:
    rr = client.read_holding_registers(102, 1, slave=1)
    if not rr.isError() and rr.registers[0] == request_id:
        done = request_id
        break
    time.sleep(0.01)
rr = client.read_holding_registers(100, 58, slave=1)
client.close()
if rr.isError():
    sys.exit("read failed")
print(json.dumps({"done_id": done, "status": rr.registers[3], "registers": rr.registers}))
