"""The bindings' cost per call over the Rust detection, and the peers on the same frames.

    cargo build --release && pip install ./python pillow && python python/bench.py [--family F]

Renders a short flight with `touchdown sim` (TOUCHDOWN_BIN, default target/release/touchdown),
then per frame: the wall time of `Detector.detect` from Python against the detector's own
`elapsed_ms` (the Rust detection), medians over repeats. Where `cv2.aruco` (opencv-python) and
`pupil_apriltags` are installed, times them on the same frames in the same process and prints
the ratios (their own markers are not in these frames: what is timed is their search of the
frame).
"""

import argparse
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

import touchdown

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(os.environ.get("TOUCHDOWN_BIN", ROOT / "target" / "release" / "touchdown"))


def median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default="square", choices=touchdown.families())
    ap.add_argument("--side-m", type=float, default=1.0)
    ap.add_argument("--scenario", default="landing-day")
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=50)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        flight = Path(tmp) / "flight"
        subprocess.run([str(BIN), "sim", "--scenario", a.scenario, "--family", a.family,
                        "--frames", str(a.frames), "--output", str(flight)],
                       check=True, capture_output=True)
        camera = touchdown.Camera.from_yaml(flight / "camera.yaml")
        frames = [np.asarray(Image.open(p)) for p in sorted(flight.glob("frame_*.png"))]
    det = touchdown.Detector(a.family, a.side_m, camera)
    overheads, walls, rusts = [], [], []
    for frame in frames:
        wall, rust = [], []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            r = det.detect(frame)
            wall.append(time.perf_counter() - t0)
            rust.append(r.elapsed_ms / 1e3)
        w, rs = statistics.median(wall), statistics.median(rust)
        walls.append(w)
        rusts.append(rs)
        overheads.append(w - rs)
    us = sorted(1e6 * o for o in overheads)
    print(f"{a.family} on {len(frames)} {camera.width}×{camera.height} frames of {a.scenario}, "
          f"{a.repeats} calls each (medians per frame):")
    print(f"  detect from Python {1e3 * statistics.median(walls):.3f} ms, the Rust detection "
          f"{1e3 * statistics.median(rusts):.3f} ms")
    print(f"  overhead per call: median {statistics.median(us):.1f} µs, "
          f"p90 {us[int(0.9 * (len(us) - 1))]:.1f} µs, max {us[-1]:.1f} µs (target ≤ 20 µs)")
    r = det.detect(frames[0])
    print(f"  to_dict() {1e6 * median_time(r.to_dict, 1000):.1f} µs")
    ours = statistics.median(walls)
    gray = [f if f.ndim == 2 else np.asarray(Image.fromarray(f).convert("L")) for f in frames]
    try:
        import cv2

        detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
        t = statistics.median(median_time(lambda g=g: detector.detectMarkers(g), 10) for g in gray)
        print(f"  cv2.aruco (DICT_4X4_50) {1e3 * t:.3f} ms a frame: {t / ours:.2f}× ours")
    except ImportError:
        print("  cv2.aruco: not installed (pip install opencv-python)")
    try:
        from pupil_apriltags import Detector as AprilTag

        at = AprilTag(families="tag36h11")
        t = statistics.median(median_time(lambda g=g: at.detect(g), 10) for g in gray)
        print(f"  pupil_apriltags (tag36h11) {1e3 * t:.3f} ms a frame: {t / ours:.2f}× ours")
    except ImportError:
        print("  pupil_apriltags: not installed (pip install pupil-apriltags)")


if __name__ == "__main__":
    main()
