"""The bindings' cost per call over the Rust detection, and the peers on the same frames.

    cargo build --release && pip install ./python pillow && python python/bench.py [--family F|all]

Renders a short flight with `touchdown sim` (TOUCHDOWN_BIN, default target/release/touchdown),
then per frame: the wall time of `Detector.detect` from Python against the detector's own
`elapsed_ms` (the Rust detection), medians over repeats; and, as the baseline that overhead is
read against, the time of the cheapest call into the module (`touchdown.families()`, under a
microsecond from warm caches) made straight after a detection: the first Python work after any
native call of milliseconds that sweeps megabytes runs from caches that call evicted, whoever
wrote it (the same trivial call after an OpenCV pipeline of the same length costs about as
much). Where `cv2.aruco` (opencv-python) and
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


# Each family's marker side, metres (the point patterns at their papers' sizes, as `sim` draws
# them), and its options (sectors' day/night choice by the clock would vary with the hour).
SIDES = {"square": 1.0, "concentric": 1.0, "helipad": 1.0, "leds": 0.46, "balls": 0.48,
         "dots": 0.21, "sectors": 1.0}
OPTIONS = {"sectors": {"mode": "day"}}


def render(family, scenario, count, tmp):
    flight = Path(tmp) / f"{family}-{scenario}"
    subprocess.run([str(BIN), "sim", "--scenario", scenario, "--family", family,
                    "--frames", str(count), "--output", str(flight)],
                   check=True, capture_output=True)
    camera = touchdown.Camera.from_yaml(flight / "camera.yaml")
    frames = [np.asarray(Image.open(p)) for p in sorted(flight.glob("frame_*.png"))]
    return camera, frames


def overhead(family, camera, frames, repeats):
    """Per frame: the median wall time of detect from Python and of the Rust detection."""
    """Per frame: the median wall time of detect from Python, of the Rust detection, and of a
    trivial call into the module straight after the detection (the cold-cache baseline)."""
    det = touchdown.Detector(family, SIDES[family], camera, **OPTIONS.get(family, {}))
    clock, trivial = time.perf_counter, touchdown.families
    walls, rusts, overheads, colds = [], [], [], []
    for frame in frames:
        wall, rust, cold = [], [], []
        for _ in range(repeats):
            r = None  # the previous result freed outside the timed call
            t0 = clock()
            r = det.detect(frame)
            t1 = clock()
            trivial()
            t2 = clock()
            wall.append(t1 - t0)
            cold.append(t2 - t1)
            rust.append(r.elapsed_ms / 1e3)
        w, rs = statistics.median(wall), statistics.median(rust)
        walls.append(w)
        rusts.append(rs)
        overheads.append(w - rs)
        colds.append(statistics.median(cold))
    us = sorted(1e6 * o for o in overheads)
    cold_us = sorted(1e6 * c for c in colds)
    return det, statistics.median(walls), statistics.median(rusts), us, cold_us


def spread(values):
    """median / p90 / max of sorted values."""
    return (f"{statistics.median(values):.1f} / {values[int(0.9 * (len(values) - 1))]:.1f} / "
            f"{values[-1]:.1f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default="square", choices=[*touchdown.families(), "all"])
    ap.add_argument("--scenario", default="landing-day")
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=50)
    a = ap.parse_args()
    families = touchdown.families() if a.family == "all" else [a.family]
    print(f"{a.frames} frames of {a.scenario} per family, {a.repeats} calls each, medians per "
          f"frame (overhead: detect's wall time from Python minus the Rust detection's own):")
    print("| family | frame | detect from Python ms | Rust detection ms | overhead µs median "
          "/ p90 / max | trivial call after it µs median / p90 / max |")
    print("|---|---|---|---|---|---|")
    worst = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for family in families:
            camera, frames = render(family, a.scenario, a.frames, tmp)
            det, wall, rust, us, cold = overhead(family, camera, frames, a.repeats)
            worst = max(worst, us[-1])
            print(f"| {family} | {camera.width}×{camera.height} | {1e3 * wall:.3f} | "
                  f"{1e3 * rust:.3f} | {spread(us)} | {spread(cold)} |", flush=True)
            if family == families[0]:
                first = (family, camera, frames, det, wall)
    print(f"worst frame's overhead over all families: {worst:.1f} µs (target ≤ 20 µs)")
    warm = sorted(1e6 * median_time(touchdown.families, 1) for _ in range(1000))
    print(f"the trivial call from warm caches: {spread(warm)} µs")
    family, camera, frames, det, ours = first
    r = det.detect(frames[0])
    print(f"to_dict() {1e6 * median_time(r.to_dict, 1000):.1f} µs, "
          f"to_json() {1e6 * median_time(r.to_json, 1000):.1f} µs")
    print(f"peers on {family}'s frames (their own markers absent: the cost of searching a frame):")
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
