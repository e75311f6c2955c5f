#!/usr/bin/env python3
"""OpenCV's reference calibration of the chessboard photos in tests/data/calibration.

Optional: touchdown never needs Python. This runs what the OpenCV calibration tutorial runs
(findChessboardCorners, cornerSubPix, calibrateCamera with the 5-coefficient model) twice: with the
tutorial's cornerSubPix window (winSize 11, a 23×23 window) and with winSize 7 (15×15), and prints
the figures tests/calibrate.rs compares touchdown's calibration with. On these 640×480 photos the
23×23 window reaches the board's outline and neighbouring squares in oblique views and moves some
corners by pixels (left02 by 6 px), which shows in its RMS; winSize 7 gives OpenCV's lowest RMS.
With --touchdown-json (the output of `touchdown calibrate --json`), it also runs calibrateCamera
on touchdown's own corners, which compares the two optimisers on identical input.

    pip install opencv-python-headless numpy
    python3 scripts/opencv_calibrate.py tests/data/calibration/*.jpg
"""
import argparse
import json
import sys

import cv2
import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("images", nargs="+")
    ap.add_argument("--cols", type=int, default=9)
    ap.add_argument("--rows", type=int, default=6)
    ap.add_argument("--square-m", type=float, default=0.025)
    ap.add_argument("--touchdown-json", help="touchdown calibrate --json output")
    args = ap.parse_args()
    out = {"opencv": cv2.__version__}
    for win in (11, 7):
        out[f"winsize_{win}"] = run(args, win)
    if args.touchdown_json:
        with open(args.touchdown_json) as f:
            report = json.load(f)
        pts = [np.array(v["corners_px"], np.float32).reshape(-1, 1, 2) for v in report["views"]]
        size = (report["image_width"], report["image_height"])
        out["touchdown_corners"] = calibrate(args, pts, size)
        out["touchdown_corners"]["touchdown_said"] = {
            k: report[k] for k in ("rms_px", "fx", "fy", "cx", "cy")
        }
    print(json.dumps(out, indent=2))


def object_points(args):
    objp = np.zeros((args.rows * args.cols, 3), np.float32)
    objp[:, :2] = np.mgrid[0 : args.cols, 0 : args.rows].T.reshape(-1, 2) * args.square_m
    return objp


def calibrate(args, img, size):
    objp = object_points(args)
    obj = [objp] * len(img)
    rms, k, d, rvecs, tvecs = cv2.calibrateCamera(obj, img, size, None, None)
    per_image = []
    for o, i, r, t in zip(obj, img, rvecs, tvecs):
        proj, _ = cv2.projectPoints(o, r, t, k, d)
        diff = proj.reshape(-1, 2) - i.reshape(-1, 2)
        per_image.append(float(np.sqrt(np.mean(np.sum(diff**2, axis=1)))))
    return {
        "rms_px": rms,
        "fx": k[0, 0],
        "fy": k[1, 1],
        "cx": k[0, 2],
        "cy": k[1, 2],
        "dist_k1_k2_p1_p2_k3": d.ravel().tolist(),
        "per_image_rms_px": per_image,
    }


def run(args, win):
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
    img, found, first_last, size = [], {}, {}, None
    for path in args.images:
        gray = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        if gray is None:
            print(f"{path}: unreadable", file=sys.stderr)
            continue
        size = gray.shape[::-1]
        ok, corners = cv2.findChessboardCorners(
            gray,
            (args.cols, args.rows),
            cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE,
        )
        name = path.split("/")[-1]
        found[name] = bool(ok)
        if not ok:
            continue
        corners = cv2.cornerSubPix(gray, corners, (win, win), (-1, -1), crit)
        img.append(corners.reshape(-1, 1, 2))
        c = corners.reshape(-1, 2)
        first_last[name] = [c[0].round(2).tolist(), c[-1].round(2).tolist()]
    out = calibrate(args, img, size)
    out["found"] = found
    out["first_and_last_corner"] = first_last
    return out


if __name__ == "__main__":
    main()
