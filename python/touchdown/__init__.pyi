"""Type stubs of touchdown's Python bindings (see the package's docstring)."""

from os import PathLike
from typing import Any, Literal, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

Family = Literal["square", "concentric", "helipad", "leds", "balls", "dots", "sectors"]

class CameraError(Exception):
    """A camera file that cannot be read or describes no valid camera."""

class Camera:
    """A calibrated camera (intrinsics, distortion, image size)."""

    def __init__(
        self,
        k: Sequence[Sequence[float]] | npt.ArrayLike,
        dist: Sequence[float] | npt.ArrayLike,
        size: Tuple[int, int],
        model: Literal["plumb_bob", "equidistant", "fisheye"] = "plumb_bob",
    ) -> None:
        """From OpenCV's calibration: K 3×3, the coefficients, (width, height)."""
    @staticmethod
    def from_yaml(path: Union[str, PathLike[str]]) -> Camera:
        """A ROS camera_info YAML or OpenCV FileStorage file, as `touchdown detect --camera`."""
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def k(self) -> npt.NDArray[np.float64]: ...
    @property
    def dist(self) -> list[float]: ...
    @property
    def model(self) -> str: ...

class FilteredPose:
    """The tracker's pose after a frame (``Detection.filtered`` with ``track=True``)."""

    @property
    def valid(self) -> bool: ...
    @property
    def confirmed(self) -> bool: ...
    @property
    def tvec(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def rvec(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def velocity_mps(self) -> Optional[npt.NDArray[np.float64]]: ...

class Detection:
    """One frame's result: the fields of `touchdown detect`'s line."""

    @property
    def detected(self) -> bool: ...
    @property
    def center_px(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def direction_deg(self) -> Optional[float]: ...
    @property
    def rvec(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def tvec(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def reproj_err_px(self) -> Optional[float]: ...
    @property
    def elapsed_ms(self) -> float: ...
    @property
    def keypoints_px(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def notes(self) -> dict[str, Any]:
        """The family's notes on the frame (helipad's altitude_phase, light, pose_method, ...)."""
    @property
    def filtered(self) -> Optional[FilteredPose]:
        """With track=True, the filtered pose after this frame; None without."""
    def to_dict(self) -> dict[str, Any]:
        """The line `touchdown detect` writes for this frame, as a dict."""
    def to_json(self) -> str:
        """The line `touchdown detect` writes for this frame, as JSON text."""

class Detector:
    """A marker detector for one family, camera and marker size; one thread at a time."""

    def __init__(
        self,
        family: Family,
        side_m: float,
        camera: Camera,
        track: bool = False,
        fps: float = 30.0,
        mode: Literal["day", "night", "auto"] = "auto",
        night_hours: str = "19-6",
        clock: Optional[str] = None,
        delta_m: float = 1.0,
        altitude_m: Optional[float] = None,
        ball_hsv: Optional[str] = None,
        dot_hsv: Sequence[str] = (),
    ) -> None:
        """Options as ``touchdown detect``'s: ball_hsv "H0,H1,S,V", dot_hsv ["red=H0,H1,S,V", ...]."""
    def detect(
        self,
        frame: npt.NDArray[np.uint8],
        timestamp_s: Optional[float] = None,
        order: Literal["rgb", "bgr"] = "rgb",
        bayer: Optional[Literal["RGGB", "BGGR", "GRBG", "GBRG"]] = None,
    ) -> Detection:
        """Detects the marker in a uint8 H×W (gray or Bayer) or H×W×3 (RGB or BGR) frame.

        Raises ValueError for a frame of the wrong dtype, shape or size, RuntimeError when
        another thread is inside this detector's ``detect``.
        """
    @property
    def frames(self) -> int: ...

def families() -> list[str]:
    """The names of the marker families."""

def marker(family: Family, px: int = 512, side_m: float = 1.0) -> npt.NDArray[np.uint8]:
    """The family's marker as printed, a px×px uint8 gray array."""
