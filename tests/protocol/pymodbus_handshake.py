# SPDX-License-Identifier: Apache-2.0
# An independent PLC for the protocol tests: runs one LOCATE handshake with pymodbus (Debian's
# python3-pymodbus 3.0, run by /usr/bin/python3) and prints what it read as JSON.
import json
import struct
import sys
import time

from pymodbus.client import ModbusTcpClient

port, request_id = int(sys.argv[1]), int(sys.argv[2])
client = ModbusTcpClient("127.0.0.1", port=port)
if not client.connect():
    sys.exit(2)

out = {}
refused = client.write_register(100, 1, slave=1)
out["write_100_exception"] = refused.exception_code if refused.isError() else None

written = client.write_registers(0, [1, 0, request_id], slave=1)
if written.isError():
    sys.exit(3)
deadline = time.monotonic() + 10
while True:
    r = client.read_holding_registers(100, 58, slave=1)
    if r.isError():
        sys.exit(4)
    regs = r.registers
    if regs[2] == request_id:
        break
    if time.monotonic() > deadline:
        sys.exit(5)
    time.sleep(0.005)


def f32(address):
    i = address - 100
    return struct.unpack(">f", struct.pack(">HH", regs[i], regs[i + 1]))[0]


out.update({
    "ack_id": regs[1], "done_id": regs[2], "status": regs[3], "label_count": regs[4],
    "frame_seq": (regs[6] << 16) | regs[7], "cycle_ms": (regs[8] << 16) | regs[9],
    "centroid_mm": [f32(110), f32(112), f32(114)], "z_axis": [f32(128), f32(130), f32(132)],
    "euler": [f32(134), f32(136), f32(138)], "matches": regs[42],
    "size_mm": [f32(143), f32(145)],
})
client.close()
print(json.dumps(out))
