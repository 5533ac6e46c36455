"""Human-readable summaries of a plan, for stdout."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Optional, Sequence

import numpy as np

if TYPE_CHECKING:
    from ..pipeline import SurveyPlan


def plan_summary(plan: "SurveyPlan", written: Sequence[Path] = (),
                 uploaded_to: Optional[Sequence[str]] = None) -> str:
    v, c = plan.vantage, plan.certificate
    lines = [
        f"area {plan.terrain.area_m2 / 1e6:.4f} km² in {len(plan.terrain.areas)} part(s); "
        f"{len(v)} vantage points ({v.method}), altitude "
        f"{np.min(v.alt_m):.1f}–{np.max(v.alt_m):.1f} m AGL",
        f"coverage {100.0 * c.fraction_seen:.4f} % certified by {c.method}",
    ]
    for tour, m in zip(plan.fleet.tours, plan.missions):
        lines.append(f"uav-{m.uav_id}: {tour.planner} tour {tour.length_m:,.0f} m, "
                     f"{tour.time_s / 60.0:.1f} min, {len(m.items)} items ({tour.status})")
    if plan.fleet.mode == "shared-loop" and plan.fleet.revisit_period_s:
        lines.append(f"shared loop: revisit period {plan.fleet.revisit_period_s:.0f} s")
    if plan.flown:
        f = plan.flown
        lines.append(f"flown: coverage {100.0 * f.get('coverage_fraction', 0):.4f} %, "
                     f"min separation {f.get('min_separation_m', float('nan')):.1f} m, "
                     f"{f.get('mission_time_s', 0) / 60.0:.1f} min")
    if uploaded_to:
        lines.append("uploaded and verified: " + ", ".join(uploaded_to))
    lines.append(f"planned in {plan.planning_time_s:.2f} s; wrote "
                 + ", ".join(str(p) for p in written))
    return "\n".join(lines)
