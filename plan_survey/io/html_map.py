"""plan.html: one self-contained interactive map of a plan that works offline.

Leaflet 1.9.4 (BSD-2-Clause, vendored in ``assets/leaflet``) is inlined into the page with
its images as data: URIs, so the file opens from a USB stick in the field with no network.
Base tiles are off by default; pass ``tile_url`` (or set ``PLAN_SURVEY_TILE_URL``) to add a
tile layer (then, of course, the tiles need the network).

Layers: DEM hillshade (when there is a DEM), coverage count (how many vantage points see
each cell, off by default), areas (with holes), obstacles (shaded by height), no-fly zones,
uncovered ground (if any), vantage points (SVG circle markers of class ``vantage-marker``,
coloured by altitude AGL), their footprints (class ``footprint``), each UAV's tour (class
``tour-line``, own colour, start marker and direction arrows), home. Clicking a vantage point shows its
index, altitude, footprint radius, the ground it sees and the ground only it sees, and which
UAV visits it. A table (plain HTML, readable without JavaScript) lists per UAV the tour
length, time, mission item count and altitude range.

Coordinates: WGS84 lat/lon converted from the terrain's local frame; altitudes AGL.
"""
from __future__ import annotations

import base64
import html
import json
import math
import os
import re
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Optional

import numpy as np
from shapely.geometry import LineString

from ..mission.items import capture_points
from .palette import AREA_EDGE, AREA_FILL, NO_FLY_COLOUR, UNCOVERED_COLOUR, uav_colour

if TYPE_CHECKING:
    from ..plan import SurveyPlan

#: tour paths are simplified to this tolerance (m) before export: a view, not the mission
PATH_TOLERANCE_M = 0.25
#: direction arrows drawn per tour
ARROWS_PER_TOUR = 10
TILE_URL_ENV = "PLAN_SURVEY_TILE_URL"


def _asset(name: str) -> bytes:
    return resources.files("plan_survey.io").joinpath("assets", "leaflet", name).read_bytes()


def leaflet_css() -> str:
    """Leaflet's CSS with its url(images/…) references inlined as data: URIs."""
    css = _asset("leaflet.css").decode("utf-8")

    def inline(match: re.Match) -> str:
        name = match.group(1)
        data = base64.b64encode(_asset(f"images/{name}")).decode("ascii")
        return f"url(data:image/png;base64,{data})"

    return re.sub(r"url\(images/([A-Za-z0-9_.-]+\.png)\)", inline, css)


def leaflet_js() -> str:
    return _asset("leaflet.js").decode("utf-8")


def _latlon(terrain, xy: np.ndarray, digits: int = 8) -> list[list[float]]:
    xy = np.asarray(xy, float).reshape(-1, 2)
    lon, lat = terrain.frame.to_wgs84(xy[:, 0], xy[:, 1])
    return [[round(float(a), digits), round(float(b), digits)]
            for a, b in zip(np.atleast_1d(lat), np.atleast_1d(lon))]


def _rings(terrain, poly) -> list:
    """[outer, hole, …] rings as [[lat, lon], …] (Leaflet's polygon-with-holes form)."""
    return [_latlon(terrain, np.asarray(r.coords)[:, :2]) for r in [poly.exterior, *poly.interiors]]


def _polygons(geom) -> list:
    if geom is None or geom.is_empty:
        return []
    if geom.geom_type == "Polygon":
        return [geom]
    return [p for g in getattr(geom, "geoms", []) for p in _polygons(g)]


def _bearing_deg(a_latlon, b_latlon) -> float:
    """Screen bearing (deg clockwise from north) of a→b on a Mercator map."""
    dlat = b_latlon[0] - a_latlon[0]
    dlon = (b_latlon[1] - a_latlon[1]) * math.cos(math.radians(a_latlon[0]))
    return math.degrees(math.atan2(dlon, dlat)) % 360.0


def _tour_data(plan, k: int, tour, mission) -> dict:
    t = plan.terrain
    p = np.asarray(tour.path_m, float)
    line = LineString(p[:, :2]) if len(p) >= 2 else None
    simple = np.asarray(line.simplify(PATH_TOLERANCE_M).coords) if line is not None else p[:, :2]
    path = _latlon(t, simple)
    arrows = []
    if line is not None and line.length > 0:
        for frac in (np.arange(ARROWS_PER_TOUR) + 0.5) / ARROWS_PER_TOUR:
            s = frac * line.length
            a, b = line.interpolate(s), line.interpolate(min(line.length, s + 1.0))
            la, lb = _latlon(t, np.array([[a.x, a.y], [b.x, b.y]]))
            arrows.append({"at": la, "bearing_deg": round(_bearing_deg(la, lb), 1)})
    wps = list(tour.waypoints)
    first = next((w for w in wps if w.vantage_index is not None), wps[0] if wps else None)
    start = _latlon(t, [[first.x_m, first.y_m]])[0] if first is not None else path[0]
    alts = [w.alt_m for w in wps] or [float(np.min(p[:, 2])), float(np.max(p[:, 2]))]
    return {"uav": mission.uav_id, "colour": uav_colour(k), "path": path, "arrows": arrows,
            "start": start, "length_m": float(tour.length_m), "time_s": float(tour.time_s),
            "items": len(mission.items), "alt_min_m": float(min(alts)),
            "alt_max_m": float(max(alts)), "planner": tour.planner, "status": str(tour.status),
            "order": [int(i) for i in tour.order],
            "triggers": [[round(float(w.lat_deg), 8), round(float(w.lon_deg), 8)]
                         for w in capture_points(mission)]}


#: largest side (pixels) of the raster layers (hillshade, coverage count)
RASTER_PX = 640
#: colours of the coverage-count layer: index = count (last = that many or more); 0 = red
COUNT_COLOURS = [UNCOVERED_COLOUR, "#d9f0a3", "#7fcdbb", "#41b6c4", "#2c7fb8", "#253494"]


def _hex_rgb(h: str) -> tuple[int, int, int]:
    return tuple(int(h[k:k + 2], 16) for k in (1, 3, 5))


def _merc_y(lat_deg):
    return np.log(np.tan(np.pi / 4 + np.radians(lat_deg) / 2))


def _raster_grid(terrain, max_px: int = RASTER_PX, pad_frac: float = 0.05):
    """Pixel centres of an image that Leaflet stretches over lat/lon bounds: uniform in
    longitude and in Web-Mercator y (what Leaflet's imageOverlay assumes), converted to the
    local frame. Returns (x (h, w), y (h, w), [[south, west], [north, east]], pixel size m)."""
    minx, miny, maxx, maxy = terrain.region.bounds
    pad = pad_frac * max(maxx - minx, maxy - miny, 1.0)
    cx = np.array([minx - pad, maxx + pad, maxx + pad, minx - pad])
    cy = np.array([miny - pad, miny - pad, maxy + pad, maxy + pad])
    lon, lat = terrain.frame.to_wgs84(cx, cy)
    west, east, south, north = float(min(lon)), float(max(lon)), float(min(lat)), float(max(lat))
    yn, ys = float(_merc_y(north)), float(_merc_y(south))
    xw, xe = np.radians(west), np.radians(east)
    if (xe - xw) >= (yn - ys):
        w, h = max_px, max(2, int(round(max_px * (yn - ys) / (xe - xw))))
    else:
        h, w = max_px, max(2, int(round(max_px * (xe - xw) / (yn - ys))))
    lons = west + (np.arange(w) + 0.5) / w * (east - west)
    mys = yn - (np.arange(h) + 0.5) / h * (yn - ys)  # row 0 is the northern edge
    lats = np.degrees(2 * np.arctan(np.exp(mys)) - np.pi / 2)
    LON, LAT = np.meshgrid(lons, lats)
    x, y = terrain.frame.to_local(LON.ravel(), LAT.ravel())
    x, y = np.asarray(x).reshape(h, w), np.asarray(y).reshape(h, w)
    px_m = float(np.hypot(x[0, 1] - x[0, 0], y[0, 1] - y[0, 0]))
    return x, y, [[south, west], [north, east]], px_m


def hillshade(z: np.ndarray, x: np.ndarray, y: np.ndarray, azimuth_deg: float = 315.0,
              altitude_deg: float = 45.0) -> np.ndarray:
    """Lambertian shade in [0, 1] of the surface z(x, y) (local metres, any grid orientation)
    lit from ``azimuth_deg`` (clockwise from north) at ``altitude_deg`` above the horizon."""
    # gradient by the chain rule on the grid's own axes (rows, columns) -> east/north slopes
    z_r, z_c = np.gradient(z)
    x_r, x_c = np.gradient(x)
    y_r, y_c = np.gradient(y)
    det = x_c * y_r - x_r * y_c
    det = np.where(np.abs(det) < 1e-12, 1e-12, det)
    dzdx = (z_c * y_r - z_r * y_c) / det
    dzdy = (z_r * x_c - z_c * x_r) / det
    az, alt = np.radians(azimuth_deg), np.radians(altitude_deg)
    light = np.array([np.sin(az) * np.cos(alt), np.cos(az) * np.cos(alt), np.sin(alt)])
    norm = np.sqrt(dzdx ** 2 + dzdy ** 2 + 1.0)
    shade = (-dzdx * light[0] - dzdy * light[1] + light[2]) / norm
    return np.clip(shade, 0.0, 1.0)


def _rasters(plan, coverage) -> list[dict]:
    """Image layers: the DEM hillshade (when there is a DEM) and the coverage count."""
    from .png import png_data_uri

    t = plan.terrain
    if t.is_flat and coverage is None:
        return []
    x, y, bounds, px_m = _raster_grid(t)
    out = []
    if not t.is_flat:
        z = t.ground_amsl(x.ravel(), y.ravel()).reshape(x.shape)
        ok = np.isfinite(z)
        shade = hillshade(np.where(ok, z, np.nanmin(z) if ok.any() else 0.0), x, y)
        rgba = np.zeros(x.shape + (4,), np.uint8)
        rgba[..., :3] = (40 + 215 * shade[..., None]).astype(np.uint8)
        rgba[..., 3] = np.where(ok, 170, 0)
        out.append({"name": "terrain (DEM hillshade)", "uri": png_data_uri(rgba),
                    "bounds": bounds, "on": True, "opacity": 1.0,
                    "range_m": [float(np.nanmin(z)), float(np.nanmax(z))]})
    if coverage is not None:
        res = coverage.resolution_m
        j = np.floor((x - (coverage.x_m[0] - res / 2)) / res).astype(int)
        i = np.floor((y - (coverage.y_m[0] - res / 2)) / res).astype(int)
        ny, nx = coverage.count.shape
        valid = (i >= 0) & (i < ny) & (j >= 0) & (j < nx)
        ic, jc = np.clip(i, 0, ny - 1), np.clip(j, 0, nx - 1)
        inside = valid & coverage.inside[ic, jc]
        count = np.minimum(coverage.count[ic, jc], len(COUNT_COLOURS) - 1)
        palette = np.array([_hex_rgb(c) for c in COUNT_COLOURS], np.uint8)
        rgba = np.zeros(x.shape + (4,), np.uint8)
        rgba[..., :3] = palette[count]
        rgba[..., 3] = np.where(inside, 190, 0)
        out.append({"name": "coverage count", "uri": png_data_uri(rgba), "bounds": bounds,
                    "on": False, "opacity": 1.0, "colours": COUNT_COLOURS,
                    "method": coverage.method, "resolution_m": res})
    return out


def map_data(plan: "SurveyPlan", *, coverage=None) -> dict:
    """Everything the page draws, as plain JSON-able data (lat/lon, metres, seconds)."""
    t, v, c = plan.terrain, plan.vantage, plan.certificate
    notes = []
    if coverage is None and len(v):
        from ..mission.coverage.cell_map import coverage_map, view_resolution_m
        try:
            coverage = coverage_map(t, v, plan.camera,
                                    resolution_m=view_resolution_m(t, c, 250, finest_cells=300))
        except Exception as exc:  # noqa: BLE001 - a view must not stop the mission files
            # the page is still written (the missions are what is flown), and says why
            notes.append(f"coverage details not computed ({type(exc).__name__}: {exc})")
            coverage = None
    tours = [_tour_data(plan, k, tour, m)
             for k, (tour, m) in enumerate(zip(plan.fleet.tours, plan.missions))]
    visit: dict[int, tuple[int, int]] = {}
    for tour in tours:
        for pos, i in enumerate(tour["order"]):
            visit.setdefault(i, (tour["uav"], pos + 1))
    pts = _latlon(t, v.xy_m) if len(v) else []
    corners = None
    if getattr(v, "yaw_deg", None) is not None and len(v) and plan.camera.is_rectangular:
        # rectangle footprints: each photo's whole footprint at its yaw (overlaps ignored)
        from ..mission.coverage.rect import full_footprint_corners_m
        corners = full_footprint_corners_m(v.xy_m, v.alt_m, v.yaw_deg, plan.camera)
    vantage = []
    for i in range(len(v)):
        uav, pos = visit.get(i, (None, None))
        entry = {"i": i, "lat": pts[i][0], "lon": pts[i][1], "alt_m": round(float(v.alt_m[i]), 3),
                 "r_m": round(float(v.footprint_radius_m[i]), 3), "uav": uav, "visit": pos}
        if corners is not None:
            entry["rect"] = _latlon(t, corners[i])
        if coverage is not None and coverage.seen_cells:
            entry["seen_m2"] = round(coverage.seen_area_m2(i), 1)
            entry["sole_m2"] = round(coverage.sole_area_m2(i), 1)
        vantage.append(entry)
    return {
        "source": str(t.source),
        "area_m2": float(t.area_m2),
        "coverage_fraction": float(c.fraction_seen),
        "certificate_method": c.method,
        "coverage_map_method": coverage.method if coverage is not None else None,
        "coverage_map_resolution_m": coverage.resolution_m if coverage is not None else None,
        "vantage_method": v.method,
        "fleet_mode": plan.fleet.mode,
        "areas": [_rings(t, a) for a in t.areas],
        "obstacles": [{"rings": _rings(t, o.footprint), "height_m": float(o.height_m)}
                      for o in t.obstacles],
        "no_fly": [_rings(t, z) for z in t.no_fly],
        "uncovered": [_rings(t, p) for p in _polygons(getattr(c, "uncovered", None))],
        "home": _latlon(t, [t.home_xy_m])[0],
        "launch_points": _latlon(t, list(t.launches_xy_m)),
        "vantage": vantage,
        "tours": tours,
        "rasters": _rasters(plan, coverage),
        "notes": notes,
        "path_safety": _path_safety_data(plan),
    }


def _path_safety_data(plan) -> dict | None:
    """The path certificate's verdict and its worst leg (the closest the flown path comes to
    an obstacle, a no-fly zone or the ground), for the page to mark."""
    ps = getattr(plan, "path_safety", None)
    if ps is None:
        return None
    worst = ps.worst_leg or None
    leg = None
    if worst and worst.get("from_m") and worst.get("to_m"):
        xy = np.array([worst["from_m"][:2], worst["to_m"][:2]], float)
        leg = _latlon(plan.terrain, xy)
    return {"certified": bool(ps.certified), "min_clearance_m": ps.min_clearance_m,
            "legs_checked": ps.legs_checked, "worst": worst, "worst_latlon": leg}


def _path_safety_text(data: dict) -> str:
    ps = data.get("path_safety")
    if not ps:
        return "not checked"
    verdict = "certified safe" if ps["certified"] else "NOT certified safe"
    w = ps.get("worst") or {}
    where = (f"; closest: uav-{w['uav']} leg {w['index']} ({html.escape(str(w['kind']))}), "
             f"dashed on the map" if w else "")
    return (f"{verdict}: {ps['legs_checked']} legs, min clearance "
            f"{ps['min_clearance_m']:.1f} m{where}")


def _timeline_svg(plan) -> str:
    """The schedule of sorties as one bar per UAV (empty without sorties): each sortie a box
    from its take-off to its landing, labelled with its number and battery share."""
    sorties = list(plan.fleet.sorties)
    if not sorties:
        return ""
    uavs = sorted({s.uav for s in sorties})
    end = max(s.start_s + s.duration_s for s in sorties) or 1.0
    w, row, left = 360.0, 18, 44
    scale = (w - left - 4) / end
    several = len(plan.terrain.launches_xy_m) > 1
    parts = []
    for r, u in enumerate(uavs):
        y = 14 + r * row
        parts.append(f'<text x="0" y="{y + 11}">uav-{u}</text>')
        for s in (s for s in sorties if s.uav == u):
            x = left + s.start_s * scale
            parts.append(
                f'<rect class="sortie" x="{x:.1f}" y="{y}" width="{max(s.duration_s * scale, 1):.1f}"'
                f' height="{row - 4}" fill="{uav_colour(u - 1)}"><title>uav-{u} sortie '
                f'{s.index}: {s.start_s / 60:.1f}–{(s.start_s + s.duration_s) / 60:.1f} min, '
                f'{100 * s.energy_fraction:.0f} % of a battery'
                f'{f", from home {s.home}" if several else ""}</title></rect>'
                f'<text x="{x + 2:.1f}" y="{y + 11}" fill="#fff">{s.index}</text>')
    h = 14 + len(uavs) * row + 4
    return (f'<svg id="timeline" width="{w:.0f}" height="{h}" font-size="10">'
            f'<text x="0" y="10">sorties, 0–{end / 60:.1f} min</text>{"".join(parts)}</svg>\n')


def _summary_html(data: dict, plan) -> str:
    alts = [p["alt_m"] for p in data["vantage"]]
    alt = f"{min(alts):.1f}–{max(alts):.1f} m AGL" if alts else "–"
    rows = []
    for tour in data["tours"]:
        rows.append(
            f'<tr class="uav-row" data-uav="{tour["uav"]}">'
            f'<td><span class="swatch" style="background:{tour["colour"]}"></span>'
            f'uav-{tour["uav"]}</td>'
            f'<td>{tour["length_m"] / 1000:.2f}</td><td>{tour["time_s"] / 60:.1f}</td>'
            f'<td>{tour["items"]}</td>'
            f'<td>{tour["alt_min_m"]:.1f}–{tour["alt_max_m"]:.1f}</td>'
            f'<td>{html.escape(tour["planner"])} ({html.escape(tour["status"])})</td></tr>')
    from .summary import low_waypoint_warnings
    warnings = "".join(f'<p class="warn">{html.escape(w.strip())}</p>'
                       for w in low_waypoint_warnings(plan) + data.get("notes", []))
    return f"""
<h1>{html.escape(Path(data["source"]).name)}</h1>
<dl>
<dt>area</dt><dd>{data["area_m2"] / 1e6:.4f} km²</dd>
<dt>coverage</dt><dd id="coverage">{100 * data["coverage_fraction"]:.4f} %
  ({html.escape(data["certificate_method"])})</dd>
<dt>vantage points</dt><dd id="vantage-count">{len(data["vantage"])}
  ({html.escape(data["vantage_method"])})</dd>
<dt>altitude</dt><dd>{alt}</dd>
<dt>photos</dt><dd id="photo-count">{sum(len(t["triggers"]) for t in data["tours"])}
  (trigger points on the map)</dd>
<dt>fleet</dt><dd>{len(data["tours"])} UAV(s), {html.escape(data["fleet_mode"])}</dd>
<dt>flight path</dt><dd id="path-safety">{_path_safety_text(data)}</dd>
<dt>planned in</dt><dd>{plan.planning_time_s:.2f} s</dd>
</dl>
<table id="uav-table">
<thead><tr><th>UAV</th><th>length km</th><th>time min</th><th>items</th>
<th>alt m AGL</th><th>planner</th></tr></thead>
<tbody>{"".join(rows)}</tbody>
</table>
{_timeline_svg(plan)}{warnings}<div id="legend"></div>
<p class="note">Click a vantage point for what it sees; click a row to zoom to a tour.
Altitudes above the ground beneath (AGL).</p>
"""


_PAGE_CSS = """
html, body { margin: 0; height: 100%; font: 13px/1.35 system-ui, sans-serif; }
#wrap { display: flex; height: 100%; }
#map { flex: 1; background: #eef1ea; }
#side { width: 390px; overflow: auto; padding: 8px 12px; border-left: 1px solid #bbb;
        background: #fafafa; }
#side h1 { font-size: 16px; margin: 4px 0 8px; }
dl { display: grid; grid-template-columns: auto 1fr; gap: 2px 10px; margin: 0 0 10px; }
dt { color: #555; } dd { margin: 0; }
table { border-collapse: collapse; width: 100%; }
th, td { border-bottom: 1px solid #ddd; padding: 3px 4px; text-align: right; }
th:first-child, td:first-child, th:last-child, td:last-child { text-align: left; }
tr.uav-row { cursor: pointer; } td { white-space: nowrap; }
td:last-child { white-space: normal; font-size: 11px; } tr.uav-row:hover { background: #eef; }
.swatch { display: inline-block; width: 10px; height: 10px; margin-right: 4px;
          border: 1px solid #333; }
.note { color: #666; font-size: 12px; }
.warn { color: #a00; font-weight: bold; }
.tour-arrow { font-size: 14px; line-height: 14px; text-align: center;
              text-shadow: 0 0 2px #fff; }
.start-icon { border-radius: 50%; color: #fff; font-weight: bold; font-size: 11px;
              text-align: center; line-height: 18px; border: 1px solid #000; }
#legend .bar { height: 10px; border: 1px solid #999; margin: 8px 0 2px; }
#legend .ends { display: flex; justify-content: space-between; color: #444; }
"""

_PAGE_JS = r"""
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("plan-data").textContent);
  var cfg = JSON.parse(document.getElementById("plan-config").textContent);
  var map = L.map("map", { preferCanvas: false, zoomSnap: 0.25 });
  var base = {};
  if (cfg.tile_url) {
    base["tiles"] = L.tileLayer(cfg.tile_url, { maxZoom: 20, attribution: cfg.tile_attribution });
    base["tiles"].addTo(map);
  }
  var overlays = {};
  function group(name, layers) {
    var g = L.layerGroup(layers || []); g.addTo(map); overlays[name] = g; return g;
  }
  // viridis, 9 stops: altitude colour, same ramp as plan.png
  var VIRIDIS = ["#440154", "#472d7b", "#3b528b", "#2c728e", "#21918c", "#28ae80",
                 "#5ec962", "#addc30", "#fde725"];
  function ramp(stops, t) {
    t = Math.max(0, Math.min(1, t));
    var x = t * (stops.length - 1), i = Math.min(stops.length - 2, Math.floor(x)), f = x - i;
    function c(h) { return [1, 3, 5].map(function (k) { return parseInt(h.substr(k, 2), 16); }); }
    var a = c(stops[i]), b = c(stops[i + 1]);
    var mix = a.map(function (v, k) { return Math.round(v + f * (b[k] - v)); });
    return "rgb(" + mix.join(",") + ")";
  }
  var alts = data.vantage.map(function (p) { return p.alt_m; });
  var aMin = Math.min.apply(null, alts.length ? alts : [0]);
  var aMax = Math.max.apply(null, alts.length ? alts : [1]);
  function altColour(a) { return ramp(VIRIDIS, aMax > aMin ? (a - aMin) / (aMax - aMin) : 0.5); }

  map.createPane("rasters").style.zIndex = 350;  // under the vector layers (400)
  data.rasters.forEach(function (r) {
    var layer = L.imageOverlay(r.uri, r.bounds, { pane: "rasters", opacity: r.opacity,
                                                  className: "raster", interactive: false });
    overlays[r.name] = layer;
    if (r.on) layer.addTo(map);
  });
  var areas = data.areas.map(function (rings, k) {
    return L.polygon(rings, { className: "area", color: cfg.area_edge, weight: 2,
                              fillColor: cfg.area_fill, fillOpacity: 0.35 })
      .bindTooltip("area " + (k + 1));
  });
  group("areas", areas);
  var heights = data.obstacles.map(function (o) { return o.height_m; });
  var hMax = Math.max.apply(null, heights.concat([1]));
  group("obstacles", data.obstacles.map(function (o, k) {
    var shade = ramp(["#f3e0c8", "#7a4a1e", "#2b1606"], o.height_m / hMax);
    return L.polygon(o.rings, { className: "obstacle", color: "#222", weight: 1,
                                fillColor: shade, fillOpacity: 0.85 })
      .bindPopup("obstacle " + (k + 1) + ": " + o.height_m.toFixed(1) + " m high");
  }));
  if (data.no_fly.length) {
    group("no-fly", data.no_fly.map(function (rings) {
      return L.polygon(rings, { className: "no-fly", color: cfg.no_fly, weight: 2,
                                dashArray: "6 4", fillOpacity: 0.15 });
    }));
  }
  if (data.uncovered.length) {
    group("uncovered", data.uncovered.map(function (rings) {
      return L.polygon(rings, { className: "uncovered", color: cfg.uncovered, weight: 1,
                                fillColor: cfg.uncovered, fillOpacity: 0.7 });
    }));
  }
  var footprints = data.vantage.map(function (p) {
    var style = { className: "footprint", color: altColour(p.alt_m), weight: 1,
                  opacity: 0.6, fill: false, interactive: false };
    if (p.rect) { return L.polygon(p.rect, style); }     // rectangle footprints
    style.radius = p.r_m;
    return L.circle([p.lat, p.lon], style);
  });
  group("footprints", footprints);
  if (data.path_safety && data.path_safety.worst_latlon) {
    var w = data.path_safety.worst;
    group("closest leg", [L.polyline(data.path_safety.worst_latlon, {
      className: "worst-leg", color: data.path_safety.certified ? "#b36b00" : "#d00000",
      weight: 6, dashArray: "4 6", opacity: 0.95 })
      .bindTooltip("closest leg: uav-" + w.uav + " leg " + w.index + " (" + w.kind + "), " +
                   "clearance " + w.clearance_m.toFixed(2) + " m" +
                   (w.obstacle ? " to " + w.obstacle : ""), { sticky: true })]);
  }
  var tourLayers = {};
  data.tours.forEach(function (t, k) {
    // tours sharing one loop overlap: earlier UAVs are drawn wider beneath (as in plan.png)
    var widen = data.fleet_mode === "shared-loop" ? data.tours.length - 1 - k : 0;
    var line = L.polyline(t.path, { className: "tour-line uav-" + t.uav, color: t.colour,
                                    weight: 3 + 4 * widen, opacity: 0.9 })
      .bindTooltip("uav-" + t.uav + ": " + (t.length_m / 1000).toFixed(2) + " km, " +
                   (t.time_s / 60).toFixed(1) + " min, " + t.items + " items", { sticky: true });
    var parts = [line];
    t.arrows.forEach(function (a) {
      parts.push(L.marker(a.at, { interactive: false, keyboard: false, icon: L.divIcon({
        className: "tour-arrow", iconSize: [14, 14], iconAnchor: [7, 7],
        html: '<div style="color:' + t.colour + ';transform:rotate(' + a.bearing_deg +
              'deg)">&#9650;</div>' }) }));
    });
    parts.push(L.marker(t.start, { keyboard: false, icon: L.divIcon({
      className: "tour-start", iconSize: [20, 20], iconAnchor: [10, 10],
      html: '<div class="start-icon" style="background:' + t.colour + '">' + t.uav + "</div>" })
    }).bindTooltip("uav-" + t.uav + " starts surveying here"));
    tourLayers[t.uav] = group("uav-" + t.uav + " tour", parts);
    tourLayers[t.uav].line = line;
  });
  var selected = null;
  function popup(p) {
    var s = "<b>vantage point " + p.i + "</b><br>altitude " + p.alt_m.toFixed(1) +
            " m AGL<br>footprint radius " + p.r_m.toFixed(1) + " m (flat ground: " +
            (Math.PI * p.r_m * p.r_m / 1e4).toFixed(2) + " ha)";
    if (p.seen_m2 !== undefined) {
      s += "<br>sees " + (p.seen_m2 / 1e4).toFixed(2) + " ha of the area" +
           "<br>only it sees " + (p.sole_m2 / 1e4).toFixed(2) + " ha";
    }
    s += p.uav ? "<br>visited by uav-" + p.uav + " as waypoint " + p.visit : "<br>not visited";
    return s;
  }
  var markers = data.vantage.map(function (p, k) {
    var m = L.circleMarker([p.lat, p.lon], { radius: 5, className: "vantage-marker",
      color: "#111", weight: 1, fillColor: altColour(p.alt_m), fillOpacity: 1 });
    m.bindPopup(popup(p));
    m.on("click", function () {
      if (selected !== null) {
        footprints[selected].setStyle({ weight: 1, opacity: 0.6, fill: false });
      }
      footprints[k].setStyle({ weight: 3, opacity: 1, fill: true, fillOpacity: 0.15 });
      selected = k;
    });
    return m;
  });
  // trigger points (where each mission takes a photo): rings under the vantage markers, so
  // that a click still reaches the vantage point
  var triggers = [];
  data.tours.forEach(function (t) {
    t.triggers.forEach(function (ll) {
      triggers.push(L.circleMarker(ll, { radius: 8, className: "trigger-marker",
        color: t.colour, weight: 2, fill: false, interactive: false }));
    });
  });
  if (triggers.length) group("trigger points", triggers);
  group("vantage points", markers);
  group("home", (data.launch_points || [data.home]).map(function (ll, k, all) {
    return L.circleMarker(ll, { radius: 7, className: "home", color: "#fff",
                                weight: 2, fillColor: "#000", fillOpacity: 1 })
      .bindTooltip(all.length > 1 ? "home " + (k + 1) : "home");
  }));
  L.control.layers(base, overlays, { collapsed: false }).addTo(map);
  L.control.scale({ imperial: false }).addTo(map);
  var bounds = L.featureGroup(areas.concat(markers)).getBounds();
  if (bounds.isValid()) map.fitBounds(bounds, { padding: [20, 20] });
  else map.setView(data.home, 15);
  document.querySelectorAll("tr.uav-row").forEach(function (row) {
    row.addEventListener("click", function () {
      var g = tourLayers[row.getAttribute("data-uav")];
      if (g) { if (!map.hasLayer(g)) g.addTo(map); map.fitBounds(g.line.getBounds()); }
    });
  });
  var legend = document.getElementById("legend");
  legend.innerHTML = '<div>vantage altitude (m AGL)</div><div class="bar" style="background:' +
    "linear-gradient(to right," + VIRIDIS.join(",") + ')"></div><div class="ends"><span>' +
    aMin.toFixed(1) + "</span><span>" + aMax.toFixed(1) + "</span></div>";
  data.rasters.forEach(function (r) {
    if (!r.colours) return;
    legend.innerHTML += '<div style="margin-top:8px">coverage count layer (' + r.method +
      ", " + r.resolution_m.toFixed(1) + " m cells)</div>" + r.colours.map(function (c, k) {
        return '<span class="swatch" style="background:' + c + '"></span>' +
               (k === r.colours.length - 1 ? "≥" + k : k);
      }).join(" ");
  });
  window.planSurveyMap = map;  // for scripted checks
  document.body.setAttribute("data-ready", "1");
})();
"""


def _json_in_script(text: str) -> str:
    """JSON that can sit inside <script>…</script>: "<\\/" is "</" in a JSON string."""
    return text.replace("</", "<\\/").replace("<!--", "<\\u0021--")


def _js_in_script(text: str) -> str:
    """JavaScript that cannot close its <script> early (Leaflet has "</" only in strings)."""
    if re.search(r"</script|<!--", text, flags=re.IGNORECASE):
        raise ValueError("script text contains '</script' or '<!--'")
    return text


def html_document(plan: "SurveyPlan", *, tile_url: Optional[str] = None,
                  tile_attribution: str = "", coverage=None) -> str:
    """The whole page as one string (see the module docstring)."""
    data = map_data(plan, coverage=coverage)
    cfg = {"tile_url": tile_url, "tile_attribution": tile_attribution, "area_edge": AREA_EDGE,
           "area_fill": AREA_FILL, "no_fly": NO_FLY_COLOUR, "uncovered": UNCOVERED_COLOUR}
    title = html.escape(f"plan-survey: {Path(data['source']).name}")
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="plan-survey">
<title>{title}</title>
<style>{leaflet_css()}</style>
<style>{_PAGE_CSS}</style>
</head>
<body>
<div id="wrap"><div id="map"></div><div id="side">{_summary_html(data, plan)}</div></div>
<script id="plan-data" type="application/json">{_json_in_script(json.dumps(data))}</script>
<script id="plan-config" type="application/json">{_json_in_script(json.dumps(cfg))}</script>
<script>{_js_in_script(leaflet_js())}</script>
<script>{_PAGE_JS}</script>
</body>
</html>
"""


def write_html_map(plan: "SurveyPlan", path: str | Path, *, tile_url: Optional[str] = None,
                   tile_attribution: str = "") -> Path:
    """Write plan.html; ``tile_url`` (default: env ``PLAN_SURVEY_TILE_URL``, else none) adds
    a base tile layer such as ``https://tile.openstreetmap.org/{z}/{x}/{y}.png``."""
    if tile_url is None:
        tile_url = os.environ.get(TILE_URL_ENV) or None
    path = Path(path)
    path.write_text(html_document(plan, tile_url=tile_url, tile_attribution=tile_attribution),
                    encoding="utf-8")
    return path
