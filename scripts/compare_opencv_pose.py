#!/usr/bin/env python3
"""Compare touchdown's pose solver with OpenCV's on the same detected corners.

Optional: touchdown never needs Python. This renders a flight with `touchdown sim`, runs
`touchdown detect`, and solves each frame's four corners (`keypoints_px`) again with OpenCV's
solvePnP (SOLVEPNP_IPPE_SQUARE, the solver ArUco uses, and SOLVEPNP_ITERATIVE), then scores
both against the ground truth. The corners are the same, so the table compares pose solvers only.

    pip install opencv-python-headless numpy
    cargo build --release
    python3 scripts/compare_opencv_pose.py --scenario landing-day --frames 90
"""
import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile

import cv2
import numpy as np

HALF_RATIO = 0.375  # black half-side / marker side (src/markers/square.rs, BLACK_HALF_RATIO)


def read_jsonl(path):
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def read_camera(path):
    # touchdown writes ROS YAML, which cv2.FileStorage does not read: parse it by hand.
    text = open(path).read()
    def data(key):
        block = text.split(key + ":", 1)[1]
        nums = re.search(r"data:\s*\[([^\]]*)\]", block).group(1)
        return [float(x) for x in nums.split(",")]
    model = re.search(r"distortion_model:\s*(\S+)", text).group(1)
    k = np.array(data("camera_matrix")).reshape(3, 3)
    d = np.array(data("distortion_coefficients"))
    return k, d, model


def rot_err_deg(r1, r2):
    a, _ = cv2.Rodrigues(np.asarray(r1, float))
    b, _ = cv2.Rodrigues(np.asarray(r2, float))
    c = (np.trace(a @ b.T) - 1) / 2
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def stats(v):
    if not v:
        return "–"
    v = sorted(v)
    p95 = v[max(0, math.ceil(0.95 * len(v)) - 1)]
    return f"{np.mean(v):.4f} / {np.median(v):.4f} / {p95:.4f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--touchdown", default="target/release/touchdown")
    ap.add_argument("--scenario", default="landing-day")
    ap.add_argument("--camera-preset", default="global640")
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--side-m", type=float, default=1.0)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        flight = os.path.join(tmp, "flight")
        subprocess.run([a.touchdown, "sim", "--scenario", a.scenario, "--camera-preset", a.camera_preset,
                        "--frames", str(a.frames), "--seed", str(a.seed), "--side-m", str(a.side_m), "-o", flight], check=True)
        det_path = os.path.join(tmp, "det.jsonl")
        subprocess.run([a.touchdown, "detect", "--family", "square", "--side-m", str(a.side_m),
                        "--camera", os.path.join(flight, "camera.yaml"), flight, "-o", det_path], check=True)
        gt = {g["frame"]: g for g in read_jsonl(os.path.join(flight, "gt.jsonl"))}
        det = read_jsonl(det_path)
        k, d, model = read_camera(os.path.join(flight, "camera.yaml"))
    h = HALF_RATIO * a.side_m
    obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], dtype=np.float64)
    methods = {"touchdown (IPPE + LM)": [], "OpenCV SOLVEPNP_IPPE_SQUARE": [], "OpenCV SOLVEPNP_ITERATIVE": []}
    rot = {m: [] for m in methods}
    for r in det:
        g = gt[r["frame"]]
        if not r["detected"] or not g["detected"]:
            continue
        t_gt = np.array(g["tvec"])
        rng = np.linalg.norm(t_gt)
        methods["touchdown (IPPE + LM)"].append(100 * np.linalg.norm(np.array(r["tvec"]) - t_gt) / rng)
        rot["touchdown (IPPE + LM)"].append(rot_err_deg(r["rvec"], g["rvec"]))
        img = np.array(r["keypoints_px"], dtype=np.float64).reshape(-1, 1, 2)
        if model == "equidistant":
            und = cv2.fisheye.undistortPoints(img, k, d)
            kk, dd = np.eye(3), np.zeros(5)
        else:
            und, kk, dd = img, k, d
        for name, flag in [("OpenCV SOLVEPNP_IPPE_SQUARE", cv2.SOLVEPNP_IPPE_SQUARE), ("OpenCV SOLVEPNP_ITERATIVE", cv2.SOLVEPNP_ITERATIVE)]:
            ok, rv, tv = cv2.solvePnP(obj, und, kk, dd, flags=flag)
            if ok:
                methods[name].append(100 * np.linalg.norm(tv.ravel() - t_gt) / rng)
                rot[name].append(rot_err_deg(rv.ravel(), g["rvec"]))
    print(f"scenario {a.scenario}, camera {a.camera_preset}, {len(methods['touchdown (IPPE + LM)'])} frames with the marker detected")
    print("same corners for every solver; mean / median / p95\n")
    print("| solver | position error % of range | rotation error deg |")
    print("|---|---|---|")
    for m in methods:
        print(f"| {m} | {stats(methods[m])} | {stats(rot[m])} |")


if __name__ == "__main__":
    sys.exit(main())
