"""The camera model: the thesis cone and rectangular cameras from sensor, lens and image.

Oracles: the makers' published figures (DJI's Phantom 4 RTK GSD formula H/36.5 cm/px and its
84° field of view; the full-frame 35.9 × 24 mm sensor with a 35 mm lens), and fields of view
and GSDs computed by hand from those figures in the comments.
"""
from __future__ import annotations

import json
import math

import pytest

from plan_survey.cli import main
from plan_survey.models import Camera, camera_catalogue, catalogue_camera

from terrain_files import box_m, collection, feature, polygon, write


def test_phantom_4_rtk_matches_djis_published_gsd_and_fov():
    cam = catalogue_camera("phantom-4-rtk")
    # DJI: "GSD (H/36.5) cm/pixel"; pixel pitch 13.2 mm / 5472 = 2.4123 µm, f = 8.8 mm
    for h in (36.5, 50.0, 100.0, 120.0):
        assert cam.gsd_cm(h) == pytest.approx(h / 36.5, rel=2e-3)
    assert cam.dfov_deg == pytest.approx(84.0, abs=0.1)        # DJI: "FOV 84°"
    # by hand: 2·atan(6.6 / 8.8) = 73.740°, 2·atan(4.4 / 8.8) = 53.130°
    assert cam.hfov_deg == pytest.approx(73.740, abs=1e-3)
    assert cam.vfov_deg == pytest.approx(53.130, abs=1e-3)
    assert cam.fov_deg == pytest.approx(cam.vfov_deg)          # the inscribed cone
    assert cam.footprint_model == "inscribed cone"


def test_sony_rx1r_ii_fov_and_gsd_by_hand():
    cam = catalogue_camera("sony-rx1r-ii")
    # 35.9 × 24.0 mm, 35 mm lens: 2·atan(17.95/35) = 54.303°, 2·atan(12/35) = 37.849°,
    # diagonal 2·atan(21.592/35) = 63.34° (Sony: "angle of view 63°")
    assert cam.hfov_deg == pytest.approx(54.303, abs=1e-3)
    assert cam.vfov_deg == pytest.approx(37.849, abs=1e-3)
    assert cam.dfov_deg == pytest.approx(63.0, abs=0.5)
    # 7952 × 5304 px: pitches 4.5146 µm and 4.5249 µm; the coarser gives the GSD:
    # 4.5249e-3 mm · 100 m / 35 mm = 1.2928 cm/px
    assert cam.gsd_cm(100.0) == pytest.approx(1.2928, abs=1e-4)
    assert cam.height_for_gsd_m(1.2928) == pytest.approx(100.0, abs=0.01)
    w, h = cam.footprint_size_m(100.0)
    assert (w, h) == (pytest.approx(102.571, abs=1e-3), pytest.approx(68.571, abs=1e-3))
    # the inscribed cone's disk fits in the footprint and touches its short sides
    assert cam.footprint_radius_m(100.0) == pytest.approx(h / 2)


def test_cone_camera_is_unchanged():
    cam = Camera()
    assert cam.fov_deg == 60.0 and cam.footprint_model == "cone" and cam.gsd_cm(50) is None
    assert Camera(fov_deg=90).footprint_radius_m(30.0) == pytest.approx(30.0)


def test_catalogue_entries_name_their_source_and_round_trip():
    cat = camera_catalogue()
    assert len(cat) >= 4
    for name, entry in cat.items():
        assert entry["source"] and entry["published"]
        cam = catalogue_camera(name)
        assert Camera(**cam.model_dump()) == cam


def test_rectangle_needs_every_figure_and_a_consistent_fov():
    with pytest.raises(ValueError, match="needs"):
        Camera(sensor_width_mm=13.2, sensor_height_mm=8.8, focal_length_mm=8.8)
    with pytest.raises(ValueError, match="does not match"):
        Camera(fov_deg=60, sensor_width_mm=13.2, sensor_height_mm=8.8, focal_length_mm=8.8,
               image_width_px=5472, image_height_px=3648)


def _small_area(tmp_path):
    return str(write(tmp_path, collection(feature(polygon(box_m(0, 0, 150, 120))))))


@pytest.mark.parametrize("flags, flag_named", [
    (["--camera", "no-such-camera"], "--camera"),
    (["--camera", "sony-rx1r-ii", "--fov", "70"], "--fov"),
    (["--camera", "sony-rx1r-ii", "--focal-mm", "35"], "--camera"),
    (["--sensor-mm", "13.2", "8.8", "--focal-mm", "8.8"], "--image-px"),
    (["--sensor-mm", "13.2", "-8.8", "--focal-mm", "8.8", "--image-px", "5472", "3648"],
     "--sensor-mm"),
    (["--sensor-mm", "13.2", "8.8", "--focal-mm", "0", "--image-px", "5472", "3648"],
     "--focal-mm"),
    (["--sensor-mm", "13.2", "8.8", "--focal-mm", "8.8", "--image-px", "0", "3648"],
     "--image-px"),
    (["--sensor-mm", "13.2", "x", "--focal-mm", "8.8", "--image-px", "5472", "3648"],
     "--sensor-mm"),
    (["--gsd-cm", "2"], "--gsd-cm"),                                   # cone camera
    (["--camera", "phantom-4-rtk", "--gsd-cm", "0"], "--gsd-cm"),
    (["--camera", "phantom-4-rtk", "--gsd-cm", "nan"], "--gsd-cm"),
    (["--camera", "phantom-4-rtk", "--gsd-cm", "0.1"], "--gsd-cm"),    # 3.65 m < --min-alt
    (["--camera", "phantom-4-rtk", "--gsd-cm", "2", "--altitude", "100"], "--altitude"),
])
def test_bad_camera_flags_exit_2_with_one_line(tmp_path, capsys, flags, flag_named):
    out = tmp_path / "out"
    code = main([_small_area(tmp_path), "--out", str(out), "--quiet", *flags])
    err = capsys.readouterr().err
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and flag_named in lines[0], err
    assert "Traceback" not in err and not out.exists()


def test_gsd_sets_the_ceiling_and_the_report_says_inscribed_cone(tmp_path, capsys):
    out = tmp_path / "out"
    code = main([_small_area(tmp_path), "--out", str(out), "--camera", "phantom-4-rtk",
                 "--gsd-cm", "1.5", "--planner", "etsp"])
    text = capsys.readouterr().out
    assert code == 0
    report = json.loads((out / "report.json").read_text())
    ceiling = 1.5 * 36.5                                   # DJI's H/36.5, about 54.75 m
    assert report["altitude_m"]["max"] <= ceiling * 1.002
    cam = report["camera"]
    assert cam["footprint_model"] == "inscribed cone" and cam["name"] == "phantom-4-rtk"
    assert cam["gsd_cm"]["max"] <= 1.5 + 1e-9
    assert math.isclose(cam["planned_fov_deg"], cam["vfov_deg"])
    assert "footprint model: inscribed cone" in text
    assert report["coverage_fraction"] == 1.0


def test_full_camera_flags_equal_the_catalogue_entry(tmp_path, capsys):
    from plan_survey.cli import _camera, build_parser

    args = build_parser().parse_args(["x.geojson", "--sensor-mm", "13.2", "8.8", "--focal-mm",
                                      "8.8", "--image-px", "5472", "3648"])
    cam = _camera(args)
    ref = catalogue_camera("phantom-4-rtk")
    assert cam.model_copy(update={"name": ref.name}) == ref
