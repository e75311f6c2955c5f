"""The Python bindings against the command line: the same JSON lines on rendered flights, every
array layout, errors as exceptions, threads, memory.

Needs the `touchdown` binary (`cargo build --release`; `TOUCHDOWN_BIN` to name another) to
render the flights and run `touchdown detect`; Pillow to read the frames.
"""

import json
import os
import resource
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import touchdown

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TOUCHDOWN_BIN", ROOT / "target" / "release" / "touchdown"))

# Each family's marker side, metres (the point patterns at their papers' sizes, as `sim` draws them).
SIDES = {
    "square": 1.0,
    "concentric": 1.0,
    "helipad": 1.0,
    "leds": 0.46,
    "balls": 0.48,
    "dots": 0.21,
    "sectors": 1.0,
}


def run(*args):
    if not BIN.exists():
        pytest.fail(f"the touchdown binary is missing at {BIN}: run `cargo build --release` first")
    return subprocess.run([str(BIN), *map(str, args)], check=True, capture_output=True, text=True)


def render(tmp, family, frames=6, scenario="landing-day", extra=()):
    out = tmp / f"{family}-{scenario}"
    run("sim", "--scenario", scenario, "--family", family, "--frames", frames, "--output", out, *extra)
    return out


def cli_lines(flight, family, extra=()):
    done = run("detect", "--family", family, "--side-m", SIDES[family],
               "--camera", flight / "camera.yaml", *extra, flight)
    return [json.loads(line) for line in done.stdout.splitlines()]


def frames_of(flight):
    return [np.asarray(Image.open(p)) for p in sorted(flight.glob("frame_*.png"))]


def comparable(line):
    return {k: v for k, v in line.items() if k not in ("elapsed_ms", "source")}


CONTRACT = {"frame", "source", "detected", "center_px", "direction_deg", "rvec", "tvec",
            "reproj_err_px", "elapsed_ms", "keypoints_px", "filtered", "error"}


def same(array, values):
    """An attribute's NumPy array against the line's list (both None, or equal)."""
    if values is None:
        return array is None
    return array is not None and np.array_equal(np.asarray(array), np.asarray(values, float))


def attributes_match_the_line(result):
    """Every attribute of a Detection says what its JSON line says."""
    line = result.to_dict()
    assert result.detected == line["detected"]
    for name in ("center_px", "rvec", "tvec"):
        assert same(getattr(result, name), line[name]), name
    assert result.direction_deg == line["direction_deg"]
    assert result.reproj_err_px == line["reproj_err_px"]
    keypoints = line.get("keypoints_px")
    assert same(result.keypoints_px, keypoints) if keypoints else result.keypoints_px is None or \
        result.keypoints_px.shape == (0, 2)
    assert result.notes == {k: v for k, v in line.items() if k not in CONTRACT}
    if "filtered" not in line:
        assert result.filtered is None
    else:
        want, got = line["filtered"], result.filtered
        assert (got.valid, got.confirmed) == (want["valid"], want["confirmed"])
        for name in ("tvec", "rvec", "velocity_mps"):
            assert same(getattr(got, name), want[name]), name


def test_families_and_marker():
    assert touchdown.families() == list(SIDES)
    texture = touchdown.marker("square", 64)
    assert texture.shape == (64, 64) and texture.dtype == np.uint8
    assert texture.min() < 50 < 200 < texture.max()
    with pytest.raises(ValueError):
        touchdown.marker("hexagon", 64)


@pytest.mark.parametrize("family", list(SIDES))
def test_same_lines_as_the_cli(tmp_path, family):
    flight = render(tmp_path, family)
    options = ["--mode", "day"] if family == "sectors" else []
    want = cli_lines(flight, family, options)
    camera = touchdown.Camera.from_yaml(flight / "camera.yaml")
    detector = touchdown.Detector(family, SIDES[family], camera, **({"mode": "day"} if options else {}))
    results = [detector.detect(frame) for frame in frames_of(flight)]
    for result in results:
        attributes_match_the_line(result)
    got = [result.to_dict() for result in results]
    assert len(got) == len(want)
    assert sum(line["detected"] for line in want) >= 1, f"{family}: nothing found to compare"
    for g, w in zip(got, want):
        assert comparable(g) == comparable(w)


def test_tracking_gives_the_clis_filtered_pose(tmp_path):
    flight = render(tmp_path, "square", frames=8)
    want = cli_lines(flight, "square", ["--track"])
    camera = touchdown.Camera.from_yaml(flight / "camera.yaml")
    detector = touchdown.Detector("square", 1.0, camera, track=True)
    results = [detector.detect(frame) for frame in frames_of(flight)]
    for result in results:
        attributes_match_the_line(result)
    assert results[-1].filtered.valid and results[-1].filtered.confirmed
    got = [result.to_dict() for result in results]
    assert all("filtered" in g for g in got)
    assert [comparable(g) for g in got] == [comparable(w) for w in want]


def test_layouts_bgr_strided_and_bayer(tmp_path):
    flight = render(tmp_path, "balls")
    camera = touchdown.Camera.from_yaml(flight / "camera.yaml")
    frames = frames_of(flight)
    assert frames[0].ndim == 3

    def lines(frames, **kw):
        det = touchdown.Detector("balls", SIDES["balls"], camera)
        return [comparable(det.detect(f, **kw).to_dict()) for f in frames]

    rgb = lines(frames)
    assert any(line["detected"] for line in rgb)
    # BGR, as OpenCV delivers it (a reversed view: strided, copied and reordered).
    assert lines([f[..., ::-1] for f in frames], order="bgr") == rgb
    # A frame inside a wider buffer: not contiguous.
    padded = []
    for f in frames:
        big = np.zeros((f.shape[0], f.shape[1] + 8, 3), np.uint8)
        big[:, 4:-4] = f
        padded.append(big[:, 4:-4])
    assert not padded[0].flags["C_CONTIGUOUS"]
    assert lines(padded) == rgb
    # The raw mosaic, as `touchdown detect --bayer RGGB` reads it.
    mosaic = render(tmp_path, "balls", extra=("--color", "bayer"))
    want = cli_lines(mosaic, "balls", ["--bayer", "RGGB"])
    det = touchdown.Detector("balls", SIDES["balls"], camera)
    got = [comparable(det.detect(f, bayer="RGGB").to_dict()) for f in frames_of(mosaic)]
    assert frames_of(mosaic)[0].ndim == 2
    assert got == [comparable(w) for w in want]


def test_bad_frames_and_options_raise(tmp_path):
    flight = render(tmp_path, "square", frames=1)
    camera = touchdown.Camera.from_yaml(flight / "camera.yaml")
    frame = frames_of(flight)[0]
    det = touchdown.Detector("square", 1.0, camera)
    with pytest.raises(ValueError, match="uint8"):
        det.detect(frame.astype(np.float32))
    with pytest.raises(ValueError, match="uint8"):
        det.detect("not a frame")
    with pytest.raises(ValueError, match="shape"):
        det.detect(np.zeros((10, 10, 4), np.uint8))
    with pytest.raises(ValueError, match="shape"):
        det.detect(np.zeros(10, np.uint8))
    # Another size than the camera's.
    with pytest.raises(ValueError):
        det.detect(frame[:100, :100])
    with pytest.raises(ValueError, match="order"):
        det.detect(np.dstack([frame] * 3), order="rbg")
    with pytest.raises(ValueError, match="bayer"):
        det.detect(frame, bayer="XYZW")
    for kwargs in ({"mode": "dusk"}, {"night_hours": "7"}, {"clock": "25:00"}, {"fps": -1.0},
                   {"altitude_m": 0.0}):
        with pytest.raises(ValueError):
            touchdown.Detector("sectors", 1.0, camera, **kwargs)
    with pytest.raises(ValueError, match="family"):
        touchdown.Detector("hexagon", 1.0, camera)
    with pytest.raises(ValueError):
        touchdown.Detector("square", float("nan"), camera)
    # The detector still works after all that.
    assert det.detect(frame).detected


def test_camera_errors(tmp_path):
    with pytest.raises(touchdown.CameraError):
        touchdown.Camera.from_yaml(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("image_width: -3\n")
    with pytest.raises(touchdown.CameraError):
        touchdown.Camera.from_yaml(bad)


def test_four_threads_give_one_threads_results(tmp_path):
    flight = render(tmp_path, "concentric", frames=8)
    camera = touchdown.Camera.from_yaml(flight / "camera.yaml")
    frames = frames_of(flight) * 4

    def one_pass(out, k):
        det = touchdown.Detector("concentric", 1.0, camera)
        out[k] = [comparable(det.detect(f).to_dict()) for f in frames]

    t0 = time.perf_counter()
    single = {}
    one_pass(single, 0)
    t_one = time.perf_counter() - t0
    results = {}
    threads = [threading.Thread(target=one_pass, args=(results, k)) for k in range(4)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    t_four = time.perf_counter() - t0
    assert all(results[k] == single[0] for k in range(4))
    print(f"four detectors in four threads: {t_four:.3f} s for 4× the work of one pass "
          f"({t_one:.3f} s): {4 * t_one / t_four:.2f}× one thread's throughput")


def test_one_detector_in_two_threads_raises_instead_of_crashing(tmp_path):
    flight = render(tmp_path, "square", frames=1)
    camera = touchdown.Camera.from_yaml(flight / "camera.yaml")
    frame = frames_of(flight)[0]
    det = touchdown.Detector("square", 1.0, camera)
    errors = []

    def hammer():
        for _ in range(50):
            try:
                det.detect(frame)
            except RuntimeError as e:
                errors.append(str(e))

    threads = [threading.Thread(target=hammer) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    # Whatever the interleaving, every call either ran or raised; the detector still works.
    assert det.detect(frame).detected
    assert all("busy" in e and "one thread at a time" in e for e in errors), set(errors)
    assert det.frames == 201 - len(errors)
    print(f"{len(errors)} of 200 calls found the detector busy")


def test_memory_is_flat_over_ten_thousand_calls(tmp_path):
    flight = render(tmp_path, "square", frames=1)
    camera = touchdown.Camera.from_yaml(flight / "camera.yaml")
    frame = np.full((camera.height, camera.width), 128, np.uint8)
    det = touchdown.Detector("square", 1.0, camera)
    for _ in range(500):
        det.detect(frame)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for _ in range(10_000):
        det.detect(frame).to_dict()
    grown_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    print(f"peak resident set grew {grown_kib} KiB over 10,000 calls")
    assert grown_kib < 8 * 1024


def test_camera_from_opencvs_arrays_is_the_yaml_camera(tmp_path):
    flight = render(tmp_path, "square", frames=3)
    from_file = touchdown.Camera.from_yaml(flight / "camera.yaml")
    camera = touchdown.Camera(from_file.k, from_file.dist, (from_file.width, from_file.height),
                              model=from_file.model)
    assert np.array_equal(camera.k, from_file.k) and camera.dist == from_file.dist
    frames = frames_of(flight)
    a = touchdown.Detector("square", 1.0, from_file)
    b = touchdown.Detector("square", 1.0, camera)
    assert [comparable(a.detect(f).to_dict()) for f in frames] == \
        [comparable(b.detect(f).to_dict()) for f in frames]
    for k, dist, model in (
        ([[1, 0], [0, 1]], [], "plumb_bob"),
        ([[500, 1, 320], [0, 500, 240], [0, 0, 1]], [], "plumb_bob"),
        ([[500, 0, 320], [0, 500, 240], [0, 0, 1]], [0.1, 0.2, 0.3], "plumb_bob"),
        ([[500, 0, 320], [0, 500, 240], [0, 0, 1]], [0.1, 0.2, 0.3, 0.4, 0.5], "equidistant"),
        ([[500, 0, 320], [0, 500, 240], [0, 0, 1]], [], "kannala"),
        ([[-500, 0, 320], [0, 500, 240], [0, 0, 1]], [], "plumb_bob"),
    ):
        with pytest.raises(touchdown.CameraError):
            touchdown.Camera(k, dist, (640, 480), model=model)


def test_a_gray_crop_of_a_wider_buffer_reads_as_the_frame(tmp_path):
    flight = render(tmp_path, "square", frames=3)
    camera = touchdown.Camera.from_yaml(flight / "camera.yaml")
    frames = frames_of(flight)
    crops = []
    for f in frames:
        big = np.zeros((f.shape[0] + 2, f.shape[1] + 16), np.uint8)
        big[1:-1, 5:-11] = f
        crops.append(big[1:-1, 5:-11])
    assert not crops[0].flags["C_CONTIGUOUS"]
    a = touchdown.Detector("square", 1.0, camera)
    b = touchdown.Detector("square", 1.0, camera)
    assert [comparable(a.detect(f).to_dict()) for f in frames] == \
        [comparable(b.detect(c).to_dict()) for c in crops]
    # Columns every other pixel: not rows in place, copied; a frame of half the width.
    with pytest.raises(ValueError):
        b.detect(np.zeros((camera.height, 2 * camera.width), np.uint8)[:, ::2][:, :-1])


def test_the_colour_options_as_the_cli_takes_them(tmp_path):
    flight = render(tmp_path, "balls", frames=3)
    want = cli_lines(flight, "balls", ["--ball-hsv", "5,45,0.45,0.25"])
    camera = touchdown.Camera.from_yaml(flight / "camera.yaml")
    det = touchdown.Detector("balls", SIDES["balls"], camera, ball_hsv="5,45,0.45,0.25")
    assert [comparable(det.detect(f).to_dict()) for f in frames_of(flight)] == \
        [comparable(w) for w in want]
    flight = render(tmp_path, "dots", frames=3)
    want = cli_lines(flight, "dots", ["--dot-hsv", "red=340,20,0.4,0.2"])
    det = touchdown.Detector("dots", SIDES["dots"], camera=touchdown.Camera.from_yaml(
        flight / "camera.yaml"), dot_hsv=["red=340,20,0.4,0.2"])
    assert [comparable(det.detect(f).to_dict()) for f in frames_of(flight)] == \
        [comparable(w) for w in want]
    for kwargs in ({"ball_hsv": "1,2,3"}, {"dot_hsv": ["purple=1,2,0.5,0.5"]}, {"dot_hsv": ["red"]}):
        with pytest.raises(ValueError):
            touchdown.Detector("balls", 0.48, camera, **kwargs)
