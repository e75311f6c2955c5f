#!/usr/bin/env python3
"""Plays the autopilot for tests/mavlink.rs with pymavlink, an independent MAVLink implementation.

Listens on udpin:127.0.0.1:PORT, records every message touchdown sends (parsed fields when
pymavlink knows the message, raw bytes always) with the peer's receive time, and writes them as
JSON. With --px4 it behaves like PX4: it sends HEARTBEAT (a PX4 quadrotor) at 1 Hz, streams
ATTITUDE and LOCAL_POSITION_NED of a fixed vehicle state at 20 Hz, answers TIMESYNC requests with its own clock, and sends its own TIMESYNC
requests, from whose replies it estimates the offset of touchdown's clock to its own. It then
stamps LANDING_TARGET as PX4's receiver does (`handle_message_landing_target`, `sync_stamp` in
src/lib/timesync/Timesync.cpp): the message's time_usec plus the offset once the estimate has
converged, the arrival time before; the result is recorded as `px4_stamp_us`. PX4 converges
after 500 samples; this peer, whose flights last seconds, after CONVERGENCE_SAMPLES. Its
clock is time.monotonic_ns() + 1000 s, so a time stamp in the peer's clock is easy to tell from
one in touchdown's.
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
CONVERGENCE_SAMPLES = 10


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
    next_heartbeat = 0.0
    have_peer = False
    offsets_ns = []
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
            if a.px4 and msg.get_type() == "LANDING_TARGET":
                converged = len(offsets_ns) >= CONVERGENCE_SAMPLES
                rec["px4_converged"] = converged
                if converged:
                    offset = sorted(offsets_ns)[len(offsets_ns) // 2]
                    rec["px4_stamp_us"] = msg.time_usec + offset // 1000
                else:
                    rec["px4_stamp_us"] = rec["recv_peer_us"]
            records.append(rec)
            if a.px4 and msg.get_type() == "TIMESYNC":
                if msg.tc1 == 0:
                    conn.mav.timesync_send(peer_ns(), msg.ts1)
                else:
                    now = peer_ns()
                    timesync_replies.append({"tc1": msg.tc1, "ts1": msg.ts1, "now": now})
                    # PX4: offset = (ts1 + now) / 2 - tc1, its clock minus the companion's.
                    if now - msg.ts1 < 100_000_000:
                        offsets_ns.append((msg.ts1 + now) // 2 - msg.tc1)
        if a.px4 and have_peer and time.monotonic() >= next_heartbeat:
            conn.mav.heartbeat_send(
                mavutil.mavlink.MAV_TYPE_QUADROTOR, mavutil.mavlink.MAV_AUTOPILOT_PX4, 0, 0,
                mavutil.mavlink.MAV_STATE_ACTIVE,
            )
            next_heartbeat = time.monotonic() + 1.0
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
