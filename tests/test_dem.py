"""DEM loading: formats, resampling into the local frame, nodata policy, errors; altitudes."""
from __future__ import annotations

import math

import numpy as np
import pytest
import rasterio
from rasterio.transform import from_origin
from shapely.geometry import box

from plan_survey.errors import InputError
from plan_survey.io.dem import load_dem
from plan_survey.terrain.altitude import mission_altitude_m
from plan_survey.terrain.dem import EGM96_AS_AMSL, Dem
from plan_survey.terrain.frame import LocalFrame

from occlusion_cases import terrain

# a frame around the Jacksboro sample (Tennessee), UTM 16 N
FRAME = LocalFrame.for_lonlat_bounds(-84.3, 36.5, -84.2, 36.6)
X0, YTOP, RES = 230_000.0, 4_050_000.0, 10.0


def _plane_utm(x, y):
    return 100.0 + 0.01 * (x - X0) + 0.02 * (YTOP - y)


def _write(path, z, crs, transform, nodata=None, dtype="float32"):
    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0],
                       count=1, dtype=dtype, crs=crs, transform=transform,
                       nodata=nodata) as dst:
        dst.write(z.astype(dtype), 1)


@pytest.fixture
def utm_plane(tmp_path):
    nx, ny = 50, 40
    xs = X0 + RES * (np.arange(nx) + 0.5)
    ys = YTOP - RES * (np.arange(ny) + 0.5)
    gx, gy = np.meshgrid(xs, ys)
    p = str(tmp_path / "plane.tif")
    _write(p, _plane_utm(gx, gy), FRAME.crs.to_wkt(), from_origin(X0, YTOP, RES, RES))
    return p


def test_geotiff_in_local_crs_bilinear_reproduces_a_plane(utm_plane):
    area = box(X0 + 50, YTOP - 300, X0 + 300, YTOP - 50)
    dem = load_dem(utm_plane, FRAME, area=area)
    assert dem.res_m == pytest.approx(RES)
    rng = np.random.default_rng(0)
    x = rng.uniform(X0 + 50, X0 + 300, 200)
    y = rng.uniform(YTOP - 300, YTOP - 50, 200)
    # bilinear interpolation of a plane is the plane itself
    np.testing.assert_allclose(dem.elevation(x, y), _plane_utm(x, y), atol=1e-3)
    # rows run south to north: the plane rises to the south (0.02 per m), so row 0 is highest
    assert dem.z_m[0].mean() > dem.z_m[-1].mean()
    assert dem.vertical_datum.startswith("as stored")


def test_geographic_geotiff_is_resampled_into_metres(tmp_path):
    # a plane in lon/lat: z = 500 + 2000·(lon + 84.3) − 3000·(lat − 36.5)
    dx = 1 / 1200
    w, n = -84.32, 36.58
    nx, ny = 60, 60
    lon = w + dx * (np.arange(nx) + 0.5)
    lat = n - dx * (np.arange(ny) + 0.5)
    glon, glat = np.meshgrid(lon, lat)
    f = lambda lo, la: 500 + 2000 * (lo + 84.3) - 3000 * (la - 36.5)  # noqa: E731
    p = str(tmp_path / "geo.tif")
    _write(p, f(glon, glat), "EPSG:4326", from_origin(w, n, dx, dx), dtype="float64")
    cx, cy = FRAME.to_local(-84.295, 36.555)
    area = box(float(cx) - 400, float(cy) - 400, float(cx) + 400, float(cy) + 400)
    dem = load_dem(p, FRAME, area=area)
    # native spacing is 3" ≈ 74 m east-west here, 93 m north-south: the smaller one is used
    assert 70 < dem.res_m < 80
    rng = np.random.default_rng(1)
    x = rng.uniform(area.bounds[0], area.bounds[2], 300)
    y = rng.uniform(area.bounds[1], area.bounds[3], 300)
    lo, la = FRAME.to_wgs84(x, y)
    # two bilinear resamplings of a (nearly planar after projection) surface: within 0.5 m
    np.testing.assert_allclose(dem.elevation(x, y), f(lo, la), atol=0.5)
    # with an area only a window of the raster is read: same posts, same heights (up to
    # GDAL's approximate warp transformer, which interpolates per chunk: a few mm here)
    whole = load_dem(p, FRAME, resolution_m=dem.res_m)
    assert whole.shape[0] > dem.shape[0] and whole.shape[1] > dem.shape[1]
    np.testing.assert_allclose(dem.elevation(x, y), whole.elevation(x, y), atol=0.05)


def test_srtm_hgt_is_read_with_egm96_datum(tmp_path):
    # SRTM3 tile N36W085: 1201 × 1201 big-endian int16, row 0 at 37°N, posts every 3"
    n = 1201
    rows = np.arange(n)[:, None]
    cols = np.arange(n)[None, :]
    z = (200 + rows // 4 + 2 * (cols // 4)).astype(">i2")
    p = tmp_path / "N36W085.hgt"
    p.write_bytes(z.tobytes())
    lon0, lat0 = -84.6, 36.4
    cx, cy = FRAME.to_local(lon0, lat0)
    area = box(float(cx) - 150, float(cy) - 150, float(cx) + 150, float(cy) + 150)
    dem = load_dem(str(p), FRAME, area=area)
    assert dem.vertical_datum == EGM96_AS_AMSL
    r = (37.0 - lat0) * 1200
    c = (lon0 + 85.0) * 1200
    expected = 200 + r // 4 + 2 * (c // 4)
    got = float(dem.elevation(float(cx), float(cy)))
    assert abs(got - expected) <= 2.5  # staircase data, bilinear twice


def test_esri_ascii_with_prj_and_without(tmp_path):
    body = ("ncols 20\nnrows 20\nxllcorner {x}\nyllcorner {y}\ncellsize 10\n"
            "NODATA_value -9999\n").format(x=X0, y=YTOP - 200)
    body += "\n".join(" ".join(str(150 + r) for _ in range(20)) for r in range(20)) + "\n"
    asc = tmp_path / "grid.asc"
    asc.write_text(body)
    with pytest.raises(InputError, match="no coordinate reference system"):
        load_dem(str(asc), FRAME)
    (tmp_path / "grid.prj").write_text(FRAME.crs.to_wkt(version="WKT1_ESRI"))
    dem = load_dem(str(asc), FRAME, area=box(X0 + 30, YTOP - 170, X0 + 170, YTOP - 30))
    # ASCII grids list rows north first: the northern row (r = 0) is the lowest here
    # (row r's cell centre is at YTOP − 5 − 10·r; the data are linear in r)
    assert float(dem.elevation(X0 + 100, YTOP - 55)) == pytest.approx(155, abs=1e-3)
    assert float(dem.elevation(X0 + 100, YTOP - 145)) == pytest.approx(164, abs=1e-3)


def test_unreadable_and_missing_files(tmp_path):
    bad = tmp_path / "bad.tif"
    bad.write_bytes(b"II*\x00" + bytes(range(256)) * 4)
    with pytest.raises(InputError) as e:
        load_dem(str(bad), FRAME)
    assert "\n" not in str(e.value) and "DEM" in str(e.value)
    with pytest.raises(InputError, match="does not exist"):
        load_dem(str(tmp_path / "nope.tif"), FRAME)
    txt = tmp_path / "notes.tif"
    txt.write_text("this is not a raster")
    with pytest.raises(InputError, match="cannot read DEM"):
        load_dem(str(txt), FRAME)


def test_dem_not_covering_the_area(utm_plane):
    area = box(X0 + 300, YTOP - 300, X0 + 700, YTOP - 50)  # the raster ends at X0 + 500
    with pytest.raises(InputError, match="does not cover the whole area"):
        load_dem(utm_plane, FRAME, area=area)


def _with_nodata(tmp_path, mask_fn):
    nx, ny = 40, 40
    z = np.full((ny, nx), 300.0)
    rows, cols = np.mgrid[0:ny, 0:nx]
    z[mask_fn(rows, cols)] = -9999
    p = str(tmp_path / "nd.tif")
    _write(p, z, FRAME.crs.to_wkt(), from_origin(X0, YTOP, RES, RES), nodata=-9999)
    return p


def test_nodata_inside_area_is_an_error_outside_is_filled(tmp_path):
    area = box(X0 + 100, YTOP - 300, X0 + 300, YTOP - 100)   # cols 10-30, rows 10-30
    p = _with_nodata(tmp_path, lambda r, c: (r == 20) & (c == 20))
    with pytest.raises(InputError, match="nodata"):
        load_dem(p, FRAME, area=area)
    p = _with_nodata(tmp_path, lambda r, c: c < 5)            # voids west of the area only
    dem = load_dem(p, FRAME, area=area)
    assert not dem.data_mask.all()                            # some posts were filled …
    assert np.all(dem.z_m == pytest.approx(300.0))            # … with the nearest valid value
    p = _with_nodata(tmp_path, lambda r, c: (r >= 5) & (r < 35) & (c >= 5) & (c < 35))
    with pytest.raises(InputError, match="all nodata"):
        load_dem(p, FRAME, area=area)


def test_dem_queries_clamp_outside_and_grid_geometry():
    z = np.arange(12, dtype=float).reshape(3, 4)
    dem = Dem(z_m=z, x0_m=10.0, y0_m=20.0, res_m=2.0)
    assert dem.bounds == (10.0, 20.0, 16.0, 24.0)
    assert float(dem.elevation(10.0, 20.0)) == 0.0
    assert float(dem.elevation(16.0, 24.0)) == 11.0
    assert float(dem.elevation(11.0, 21.0)) == pytest.approx((0 + 1 + 4 + 5) / 4)
    assert float(dem.elevation(-100.0, 24.0)) == 8.0          # clamped to the west edge
    assert dem.max_within_m(10.0, 20.0, 0.1) == 5.0           # the cell touching the square
    assert dem.max_within_m(11.0, 21.0, 1.5) == 10.0


def test_mission_altitudes_in_three_frames():
    dem = Dem.from_function(lambda x, y: 100.0 + 0.5 * x, (-10, -10, 110, 110), 5.0)
    t = terrain(box(0, 0, 100, 100), dem=dem, home=(0.0, 0.0))
    z, f = mission_altitude_m(40.0, 10.0, 30.0, t, "relative")
    assert (z, f) == (pytest.approx(30.0 + 20.0), 6)          # ground 120 vs home 100
    z, f = mission_altitude_m(np.array([40.0]), np.array([10.0]), np.array([30.0]), t, "amsl")
    assert f == 5 and z[0] == pytest.approx(150.0)
    z, f = mission_altitude_m(40.0, 10.0, 30.0, t, "terrain")
    assert (z, f) == (pytest.approx(30.0), 11)
    flat = terrain(box(0, 0, 10, 10), ground_amsl_m=55.0)
    assert mission_altitude_m(3.0, 3.0, 20.0, flat, "relative")[0] == pytest.approx(20.0)
    assert mission_altitude_m(3.0, 3.0, 20.0, flat, "amsl")[0] == pytest.approx(75.0)
    with pytest.raises(InputError):
        mission_altitude_m(3.0, 3.0, 20.0, flat, "agl")
    assert math.isfinite(mission_altitude_m(3.0, 3.0, 20.0, flat, "terrain")[0])


def test_max_within_many_equals_the_scalar_query():
    """The vectorised window maximum is the scalar one, point by point (edges included)."""
    import numpy as np
    from plan_survey.terrain.dem import Dem

    rng = np.random.default_rng(3)
    dem = Dem(z_m=rng.uniform(0, 100, size=(17, 23)), x0_m=-5.0, y0_m=3.0, res_m=7.5)
    x = rng.uniform(-30, 200, 400)
    y = rng.uniform(-20, 150, 400)
    for r in (0.0, 2.25, 7.5, 19.0):
        many = dem.max_within_many_m(x, y, r)
        one = np.array([dem.max_within_m(a, b, r) for a, b in zip(x, y)])
        np.testing.assert_array_equal(many, one)
