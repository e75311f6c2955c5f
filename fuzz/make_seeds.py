"""Writes the seeds of the frame, pixel, MAVLink and chessboard targets (fuzz/seeds/).

    cargo build --release && python3 fuzz/make_seeds.py     # needs Pillow

Frames: each family's marker rendered by `touchdown sim` (the `touchdown` descent, its last
frames close over the marker) through a 96×72 camera, kept small so that AFL++ mutates them
quickly; written as PNG, JPEG and PGM/PPM, and the balls' as a raw Bayer mosaic too. Pixels: the same
frames raw behind frame_pixels' 7-byte header. MAVLink: the autopilot's HEARTBEAT, ATTITUDE,
LOCAL_POSITION_NED and a TIMESYNC request, MAVLink 2 frames encoded here, as datagrams.
Chessboard: one of OpenCV's sample photos (tests/data/calibration) at 320 pixels
across, PNG and JPEG (at 240 its corners are not found). The seeds are committed; this script says how they were made.
"""

import io
import math
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
SEEDS = ROOT / "fuzz" / "seeds"
BIN = ROOT / "target" / "release" / "touchdown"
# Family::ALL's order: the first byte of a frame seed picks the family by its index.
FAMILIES = ["square", "concentric", "helipad", "leds", "balls", "dots", "sectors"]
# The frame of each family's 12 that it is detected in at this size (the seeds then reach the
# pose, the tracker and the MAVLink checks).
FRAME = {"square": 6, "concentric": 7, "helipad": 7, "leds": 7, "balls": 9, "dots": 10,
         "sectors": 7}
W, H, F = 96, 72, 60.0


def camera_yaml(w, h, f):
    return f"""image_width: {w}
image_height: {h}
camera_name: fuzz-seeds
camera_matrix:
  rows: 3
  cols: 3
  data: [{f}, 0.0, {(w - 1) / 2}, 0.0, {f}, {(h - 1) / 2}, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
"""


def fov_byte(w, f):
    """frame_pixels' field-of-view byte for a pinhole of width w and focal length f."""
    return round((2 * math.degrees(math.atan(w / 2 / f)) - 30) / 140 * 255)


def write(target, name, data):
    folder = SEEDS / target
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_bytes(data)


def encoded(img, fmt, **kw):
    out = io.BytesIO()
    img.save(out, fmt, **kw)
    return out.getvalue()


def frames(tmp):
    camera = Path(tmp) / "camera.yaml"
    camera.write_text(camera_yaml(W, H, F))
    for index, family in enumerate(FAMILIES):
        flight = Path(tmp) / family
        subprocess.run([str(BIN), "sim", "--scenario", "touchdown", "--family", family,
                        "--camera", str(camera), "--frames", "12", "--supersample", "2",
                        "--texture-px", "256", "--output", str(flight)],
                       check=True, capture_output=True)
        img = Image.open(sorted(flight.glob("frame_*.png"))[FRAME[family]])
        select = bytes([index])
        write("frame_file", f"{family}.png", select + encoded(img, "PNG"))
        write("frame_file", f"{family}.jpg", select + encoded(img, "JPEG", quality=80))
        # PGM for a gray frame, PPM for a colour one (the families that read colour need it).
        write("frame_file", f"{family}.pnm", select + encoded(img, "PPM"))
        # frame_pixels: family, flags (form, tracked, frames less one), width, height, fov.
        rgb = img.mode == "RGB"
        flags = (1 if rgb else 0) | 4 | (1 << 3)
        head = struct.pack("<BBHHB", index, flags, W - 1, H - 1, fov_byte(W, F))
        write("frame_pixels", f"{family}.raw", head + img.tobytes())
        if family == "balls":
            # The raw RGGB mosaic `sim --color bayer` writes (a gray file: bit 3 of the first
            # byte), through a 160×120 camera: at 96×72 the balls are too few photosites to
            # be found in a mosaic.
            big = Path(tmp) / "camera160.yaml"
            big.write_text(camera_yaml(160, 120, 100.0))
            mosaic_flight = Path(tmp) / "balls-bayer"
            subprocess.run([str(BIN), "sim", "--scenario", "touchdown", "--family", family,
                            "--camera", str(big), "--frames", "12", "--supersample", "2",
                            "--texture-px", "256", "--color", "bayer",
                            "--output", str(mosaic_flight)], check=True, capture_output=True)
            mosaic = Image.open(sorted(mosaic_flight.glob("frame_*.png"))[8])
            write("frame_file", "balls_bayer.png", bytes([index | 8]) + encoded(mosaic, "PNG"))
            bayer_head = struct.pack("<BBHHB", index, 2 | 4, 160 - 1, 120 - 1,
                                     fov_byte(160, 100.0))
            write("frame_pixels", "balls_bayer.raw", bayer_head + mosaic.tobytes())


def crc_x25(data, extra):
    crc = 0xFFFF
    for byte in bytes(data) + bytes([extra]):
        tmp = byte ^ (crc & 0xFF)
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


def mavlink2(msg_id, payload, extra, sys_id=1, comp_id=1, seq=0):
    header = struct.pack("<BBBBBB", len(payload), 0, 0, seq, sys_id, comp_id)
    header += struct.pack("<I", msg_id)[:3]
    body = header + payload
    return b"\xfd" + body + struct.pack("<H", crc_x25(body, extra))


def mavlink():
    # HEARTBEAT (0): custom_mode, type (2 quadrotor), autopilot (3 ArduPilot, 12 PX4), base
    # mode, system status, version.
    heartbeat = lambda ap: mavlink2(0, struct.pack("<IBBBBB", 0, 2, ap, 0, 4, 3), 50)
    # ATTITUDE (30): time_boot_ms, roll, pitch, yaw and their rates.
    attitude = lambda ms, roll: mavlink2(30, struct.pack("<I6f", ms, roll, -0.02, 1.2, 0, 0, 0), 39)
    # LOCAL_POSITION_NED (32): time_boot_ms, x, y, z, vx, vy, vz.
    position = lambda ms: mavlink2(32, struct.pack("<I6f", ms, 3.0, -1.0, -5.0, 0, 0, 0), 185)
    # TIMESYNC (111): tc1 (0, a request), ts1, target system and component.
    timesync = mavlink2(111, struct.pack("<qqBB", 0, 123456789, 0, 0), 34)

    def datagram(sender, dt_ms, *messages):
        data = b"".join(messages)
        assert len(data) < 256
        return bytes([len(data), sender, dt_ms]) + data

    for name, ap in [("ardupilot", 3), ("px4", 12)]:
        seed = bytes([0]) + datagram(0, 0, heartbeat(ap)) + datagram(0, 10, attitude(100, 0.1))
        seed += datagram(1, 5, attitude(110, 0.9)) + datagram(0, 10, position(120))
        seed += datagram(0, 10, timesync, attitude(130, 0.12), position(130))
        write("mavlink_bytes", f"{name}.bin", seed)
    # A target system given (7): the heartbeat of system 1 pins nothing.
    write("mavlink_bytes", "target_system.bin",
          bytes([1, 7]) + datagram(0, 0, heartbeat(3)) + datagram(0, 10, attitude(100, 0.1)))


def chessboard():
    photo = Image.open(ROOT / "tests" / "data" / "calibration" / "left01.jpg").convert("L")
    select = bytes([(9 - 3) | ((6 - 3) << 3)])  # 9×6 inner corners
    for width, fmt, ext in [(320, "PNG", "png"), (320, "JPEG", "jpg")]:
        small = photo.resize((width, width * photo.height // photo.width), Image.LANCZOS)
        write("chessboard", f"left01_{small.width}.{ext}", select + encoded(small, fmt))


def main():
    if not BIN.exists():
        sys.exit(f"{BIN} not found: cargo build --release first")
    with tempfile.TemporaryDirectory() as tmp:
        frames(tmp)
    mavlink()
    chessboard()


if __name__ == "__main__":
    main()
