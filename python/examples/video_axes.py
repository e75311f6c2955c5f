"""Detect the marker in a video with OpenCV and draw the marker's axes on each frame.

    python video_axes.py --family square --side-m 0.5 --camera camera.yaml flight.mp4 out.mp4

Needs `pip install ./python opencv-python`. OpenCV reads the frames (BGR) and draws; touchdown
detects. Each frame's `touchdown detect` line goes to standard output.
"""

import argparse
import sys

import cv2
import numpy as np

import touchdown


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default="square", choices=touchdown.families())
    ap.add_argument("--side-m", type=float, default=1.0)
    ap.add_argument("--camera", required=True, help="ROS or OpenCV camera YAML")
    ap.add_argument("--track", action="store_true")
    ap.add_argument("video")
    ap.add_argument("output", nargs="?", help="video to write with the axes drawn")
    a = ap.parse_args()

    camera = touchdown.Camera.from_yaml(a.camera)
    capture = cv2.VideoCapture(a.video)
    if not capture.isOpened():
        sys.exit(f"cannot open {a.video}")
    fps = capture.get(cv2.CAP_PROP_FPS) or 30.0
    detector = touchdown.Detector(a.family, a.side_m, camera, track=a.track, fps=fps)
    k = camera.k
    dist = np.array(camera.dist)
    writer = None
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        result = detector.detect(frame, order="bgr")
        print(result.to_json())
        if result.detected:
            axes = np.float32([[0, 0, 0], [a.side_m / 2, 0, 0], [0, a.side_m / 2, 0],
                               [0, 0, a.side_m / 2]])
            if camera.model == "equidistant":
                pts, _ = cv2.fisheye.projectPoints(axes.reshape(-1, 1, 3), result.rvec,
                                                   result.tvec, k, dist)
            else:
                pts, _ = cv2.projectPoints(axes, result.rvec, result.tvec, k, dist)
            o, x, y, z = [tuple(int(round(c)) for c in p.ravel()) for p in pts]
            cv2.line(frame, o, x, (0, 0, 255), 3)
            cv2.line(frame, o, y, (0, 255, 0), 3)
            cv2.line(frame, o, z, (255, 0, 0), 3)
        if a.output:
            if writer is None:
                h, w = frame.shape[:2]
                writer = cv2.VideoWriter(a.output, cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
            writer.write(frame)
    if writer is not None:
        writer.release()


if __name__ == "__main__":
    main()
