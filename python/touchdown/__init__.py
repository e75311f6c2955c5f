"""touchdown: precision landing on printed markers, from Python.

Detect a landing marker in NumPy frames and get the camera's 6-DoF pose relative to it, with the
same results as the ``touchdown detect`` command::

    import touchdown
    camera = touchdown.Camera.from_yaml("camera.yaml")
    detector = touchdown.Detector("sectors", 1.0, camera)
    result = detector.detect(frame)          # uint8 H×W, H×W×3 (RGB; order="bgr"), or Bayer
    if result.detected:
        print(result.tvec, result.to_dict())

A detector releases the GIL while it works on a frame, so detectors in several threads run in
parallel; one detector serves one thread at a time (a second thread calling it while it works
gets a ``RuntimeError``).
"""

from ._touchdown import (
    Camera,
    CameraError,
    Detection,
    Detector,
    FilteredPose,
    families,
    marker,
)

__all__ = [
    "Camera",
    "CameraError",
    "Detection",
    "Detector",
    "FilteredPose",
    "families",
    "marker",
]
