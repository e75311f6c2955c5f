#!/usr/bin/env python3
"""Plays the autopilot for tests/mavlink.rs with pymavlink, an independent MAVLink implementation.

Listens on udpin:127.0.0.1:PORT, records every message touchdown sends (parsed fields when
pymavlink knows the message, raw bytes always) with the peer's receive time, and writes them as
JSON. With --px4 it behaves like PX4: it streams ATTITUDE and LOCAL_POSITION_NED of a fixed
vehicle state at 20 Hz, answers TIMESYNC requests with its own clock, and sends its own TIMESYNC
requests. Its clock is time.monotonic_ns() + 1000 s, so a time stamp in the peer's clock is
easy to tell from one in touchdown's.
"""
import argparse
import json
import math
import sys
import time

from pymavlink import mavutil

CLOCK_OFFSET_NS = 1_000_000_000_000
VEHICLE_NED = (10.0, -2.0, -5.0)
VEHICLE_RPY = (0.03, -0.02, 1.2)


def finite(v):
    """JSON has no NaN: non-finite floats become null."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, (list, tuple)):
        return [finite(x) for x in v]
    return v


def peer_ns():
    return time.monotonic_ns() + CLOCK_OFFSET_NS


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--duration", type=float, required=True)
    ap.add_argument("--px4", action="store_true")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    conn = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{a.port}", dialect="development", source_system=1, source_component=1
    )
    print("ready", flush=True)
    records, timesync_replies = [], []
    t_end = time.monotonic() + a.duration
    next_state = 0.0
    have_peer = False
    while time.monotonic() < t_end:
        msg = conn.recv_match(blocking=True, timeout=0.02)
        if msg is not None:
            have_peer = True
            if msg.get_type() == "BAD_DATA":
                continue
            rec = {
                "id": msg.get_msgId(),
                "name": msg.get_type(),
                "sysid": msg.get_srcSystem(),
                "compid": msg.get_srcComponent(),
                "recv_peer_us": peer_ns() // 1000,
                "raw_hex": bytes(msg.get_msgbuf()).hex(),
            }
            if not msg.get_type().startswith("UNKNOWN"):
                rec["fields"] = {
                    k: finite(v) for k, v in msg.to_dict().items() if k != "mavpackettype"
                }
            records.append(rec)
            if a.px4 and msg.get_type() == "TIMESYNC":
                if msg.tc1 == 0:
                    conn.mav.timesync_send(peer_ns(), msg.ts1)
                else:
                    timesync_replies.append({"tc1": msg.tc1, "ts1": msg.ts1, "now": peer_ns()})
        if a.px4 and have_peer and time.monotonic() >= next_state:
            boot_ms = (peer_ns() // 1_000_000) & 0xFFFFFFFF
            conn.mav.attitude_send(boot_ms, *VEHICLE_RPY, 0.0, 0.0, 0.0)
            conn.mav.local_position_ned_send(boot_ms, *VEHICLE_NED, 0.0, 0.0, 0.0)
            conn.mav.timesync_send(0, peer_ns())
            next_state = time.monotonic() + 0.05
    with open(a.out, "w") as f:
        json.dump(
            {
                "records": records,
                "timesync_replies": timesync_replies,
                "vehicle_ned": VEHICLE_NED,
                "vehicle_rpy": VEHICLE_RPY,
            },
            f,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
