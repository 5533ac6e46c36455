"""plan.html: self-contained, offline, and what it draws matches the plan.

The page is opened in Debian's headless Chromium (/usr/bin/chromium, installed by .ci/run)
driven by Playwright with every request that is not the file itself refused, so a CDN
reference or a missing asset fails the test. A screenshot is kept in tests/artifacts/.
"""
from __future__ import annotations

import base64
import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import shapely

from plan_survey.io.html_map import html_document, leaflet_css, write_html_map
from view_plans import make_plan

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARTIFACTS = Path(__file__).parent / "artifacts"


def _page_data(text: str) -> dict:
    m = re.search(r'<script id="plan-data" type="application/json">(.*?)</script>', text, re.S)
    return json.loads(m.group(1))


@pytest.fixture(scope="module")
def plan3():
    return make_plan(uavs=3, obstacles=True, no_fly=True, drop=4)


def test_page_is_self_contained(plan3, tmp_path):
    text = write_html_map(plan3, tmp_path / "plan.html").read_text()
    markup = re.sub(r"<script[^>]*>.*?</script>", "<script></script>", text, flags=re.S)
    # no external scripts, styles, images or fonts (the headless test below also refuses
    # every request but the file itself; Leaflet's own "leafletjs.com" credit link stays)
    assert not re.search(r"(src|href)\s*=", markup, re.I)
    assert "<link" not in markup
    assert not re.search(r"@import|url\((?!data:|#)", text)
    assert not re.search(r"unpkg|jsdelivr|cdnjs|googleapis", text)
    assert 'version="1.9.4"' in text and "leaflet-container" in text
    assert "url(images/" not in leaflet_css()


def test_page_data_matches_the_plan(plan3):
    data = _page_data(html_document(plan3))
    assert len(data["vantage"]) == len(plan3.vantage)
    assert [t["items"] for t in data["tours"]] == [len(m.items) for m in plan3.missions]
    assert [t["length_m"] for t in data["tours"]] == [t.length_m for t in plan3.fleet.tours]
    # every visited point names the UAV whose tour visits it
    for t, tour in zip(data["tours"], plan3.fleet.tours):
        for i in tour.order:
            assert data["vantage"][i]["uav"] == t["uav"]
    assert data["uncovered"], "the dropped vantage point leaves ground uncovered"
    # lat/lon back to the local frame lands on the vantage points (independent inverse)
    lat = [p["lat"] for p in data["vantage"]]
    lon = [p["lon"] for p in data["vantage"]]
    x, y = plan3.terrain.frame.to_local(lon, lat)
    assert abs(x - plan3.vantage.xy_m[:, 0]).max() < 0.01
    assert abs(y - plan3.vantage.xy_m[:, 1]).max() < 0.01


def test_tile_layer_is_off_unless_asked(plan3, monkeypatch):
    monkeypatch.delenv("PLAN_SURVEY_TILE_URL", raising=False)
    assert '"tile_url": null' in html_document(plan3)
    url = "https://tiles.example/{z}/{x}/{y}.png"
    assert json.dumps(url)[1:-1] in html_document(plan3, tile_url=url)


@pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="Debian chromium not installed "
                    "(.ci/run installs it)")
def test_page_in_headless_chromium(plan3, tmp_path):
    from playwright.sync_api import sync_playwright

    path = write_html_map(plan3, tmp_path / "plan.html")
    problems, outside = [], []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=[
            "--no-sandbox", "--disable-gpu", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--no-first-run"])
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.on("console", lambda m: problems.append(m.text) if m.type in ("error",
                                                                                  "warning")
                    else None)
            page.on("pageerror", lambda e: problems.append(f"page error: {e}"))

            def route(r):
                if r.request.url.startswith(("file:", "data:")):
                    r.continue_()
                else:
                    outside.append(r.request.url)
                    r.abort()
            page.route("**/*", route)
            page.goto(path.as_uri())
            page.wait_for_selector("body[data-ready='1']", timeout=15_000)

            assert page.locator("path.vantage-marker").count() == len(plan3.vantage)
            assert page.locator("path.footprint").count() == len(plan3.vantage)
            assert page.locator("path.tour-line").count() == len(plan3.fleet.tours)
            for k in range(len(plan3.fleet.tours)):
                assert page.locator(f"path.tour-line.uav-{k + 1}").count() == 1
            assert page.locator("path.obstacle").count() == len(plan3.terrain.obstacles)
            assert page.locator("path.uncovered").count() >= 1
            rows = page.locator("#uav-table tr.uav-row")
            assert rows.count() == len(plan3.missions)
            for r, m in enumerate(plan3.missions):
                cells = rows.nth(r).locator("td").all_inner_texts()
                assert cells[0].strip() == f"uav-{m.uav_id}" and cells[3] == str(len(m.items))

            # click a vantage point: its popup gives its altitude and footprint radius
            k = len(plan3.vantage) // 2
            page.locator("path.vantage-marker").nth(k).click(force=True)
            text = page.locator(".leaflet-popup-content").inner_text()
            assert f"vantage point {k}" in text
            assert f"altitude {plan3.vantage.alt_m[k]:.1f} m AGL" in text
            assert f"footprint radius {plan3.vantage.footprint_radius_m[k]:.1f} m" in text
            # and its footprint is highlighted (filled)
            assert page.locator("path.footprint[fill-opacity='0.15']").count() == 1

            # layers can be switched off: the tour lines go away
            layers = page.locator(".leaflet-control-layers")
            layers.get_by_text("uav-1 tour").click()
            assert page.locator("path.tour-line.uav-1").count() == 0
            # the coverage-count image is off until asked for (no DEM here: no hillshade)
            assert page.locator("img.raster").count() == 0
            layers.get_by_text("coverage count").click()
            assert page.locator("img.raster").count() == 1
            ARTIFACTS.mkdir(exist_ok=True)
            page.locator("path.vantage-marker").nth(k).click(force=True)
            page.wait_for_timeout(300)  # let the popup fade in for the picture
            page.screenshot(path=str(ARTIFACTS / "plan_html.png"))
        finally:
            browser.close()
    assert not problems, problems
    assert not outside, f"the page asked the network for {outside}"
    assert (ARTIFACTS / "plan_html.png").stat().st_size > 10_000


def test_png_encoder_round_trips_through_pillow():
    from io import BytesIO

    from PIL import Image

    from plan_survey.io.png import png_rgba

    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, size=(37, 53, 4), dtype=np.uint8)
    back = np.asarray(Image.open(BytesIO(png_rgba(img))).convert("RGBA"))
    np.testing.assert_array_equal(back, img)


@pytest.mark.parametrize("rot_deg", [0.0, 17.0])
def test_hillshade_of_a_plane_is_the_closed_form(rot_deg):
    from plan_survey.io.html_map import hillshade

    a, b = 0.3, -0.2  # z = a x + b y
    u, v = np.meshgrid(np.arange(40.0), np.arange(30.0))
    c, s = np.cos(np.radians(rot_deg)), np.sin(np.radians(rot_deg))
    x, y = 5 * (c * u - s * v), 5 * (s * u + c * v)  # a rotated, scaled grid
    shade = hillshade(a * x + b * y, x, y, azimuth_deg=315.0, altitude_deg=45.0)
    az, alt = np.radians(315.0), np.radians(45.0)
    light = np.array([np.sin(az) * np.cos(alt), np.cos(az) * np.cos(alt), np.sin(alt)])
    want = np.array([-a, -b, 1.0]) @ light / np.sqrt(a * a + b * b + 1)
    np.testing.assert_allclose(shade, want, atol=1e-9)


def test_raster_layers_are_where_the_ground_is(plan3):
    """Decode the coverage layer and look up pixels by an independent lat/lon → Mercator
    → pixel conversion: red on the uncovered piece, a count colour at vantage points."""
    from io import BytesIO

    from PIL import Image

    from plan_survey.io.html_map import COUNT_COLOURS

    data = _page_data(html_document(plan3))
    (cov,) = [r for r in data["rasters"] if r["name"] == "coverage count"]
    img = np.asarray(Image.open(BytesIO(base64.b64decode(cov["uri"].split(",", 1)[1])))
                     .convert("RGBA"))
    (south, west), (north, east) = cov["bounds"]
    h, w = img.shape[:2]

    def merc(lat):
        return math.log(math.tan(math.pi / 4 + math.radians(lat) / 2))

    def pixel(x, y):
        lon, lat = plan3.terrain.frame.to_wgs84(x, y)
        col = int((float(lon) - west) / (east - west) * w)
        row = int((merc(north) - merc(float(lat))) / (merc(north) - merc(south)) * h)
        return img[row, col]

    red = np.array([int(COUNT_COLOURS[0][k:k + 2], 16) for k in (1, 3, 5)])
    piece = max(shapely.get_parts(plan3.certificate.uncovered), key=lambda g: g.area)
    p = piece.representative_point()
    assert pixel(p.x, p.y)[3] > 0 and np.all(pixel(p.x, p.y)[:3] == red)
    seen = 0
    for (x, y) in plan3.vantage.xy_m:
        if not plan3.terrain.region.buffer(-3).contains(shapely.Point(x, y)):
            continue
        if any(o.footprint.buffer(3).contains(shapely.Point(x, y))
               for o in plan3.terrain.obstacles):
            continue
        px = pixel(x, y)
        assert px[3] > 0 and not np.all(px[:3] == red)
        seen += 1
    assert seen >= 5


def test_dem_hillshade_layer_is_on_and_spans_the_dem_range():
    plan = make_plan(uavs=1, dem=True)
    data = _page_data(html_document(plan))
    (hill,) = [r for r in data["rasters"] if r["name"].startswith("terrain")]
    assert hill["on"]
    lo, hi = hill["range_m"]
    assert 900.0 <= lo < 905.0 and 955.0 < hi <= 960.0  # the fixture's 60 m hill on 900 m
    assert not [r for r in data["rasters"] if r["name"] == "coverage count"][0]["on"]


def test_a_failing_coverage_view_still_writes_the_page(plan3, monkeypatch):
    """The missions are what is flown: a failing view detail must not stop the files."""
    import plan_survey.mission.coverage.cell_map as cm

    def broken(*a, **k):
        raise RuntimeError("boom")
    monkeypatch.setattr(cm, "coverage_map", broken)
    text = html_document(plan3)
    data = _page_data(text)
    assert data["notes"] == ["coverage details not computed (RuntimeError: boom)"]
    assert "seen_m2" not in data["vantage"][0]
    assert "coverage details not computed" in text and len(data["vantage"]) == len(plan3.vantage)
