"""The sentences of the diagnostic agent's alarms that say more than "<subject>: <what>", from their data."""

from __future__ import annotations

import math

from .alarm import Alarm

__all__ = ["explain_cross", "explain_motion", "explain_obstacle"]


def explain_cross(alarm: Alarm) -> str:
    """The sentence of a cross check's alarm: what disagrees, by how much, and why this sensor."""
    d = alarm.detail
    why = d.get("why") or "inconsistent"
    numbers = []
    for key, unit in (("residual_m_s", "m/s"), ("cusum_m", "m unexplained"), ("residual_x_m_s2", "m/s^2 (x)"),
                      ("residual_y_m_s2", "m/s^2 (y)"), ("residual_z_m_s2", "m/s^2 (z)")):
        v = d.get(key)
        if isinstance(v, float) and math.isfinite(v):
            numbers.append(f"{v:+.3f} {unit}" if "unexplained" not in unit else f"{v:.2f} {unit}")
    return f"{alarm.subject}: {why}" + (f" ({', '.join(numbers)})" if numbers else "")


def explain_motion(alarm: Alarm) -> str:
    d = alarm.detail
    if d.get("frozen"):
        speed = d.get("speed_m_s")
        moving = f"at {speed:.2f} m/s" if isinstance(speed, float) else "(turning)"
        return f"camera: the lines in the image are frozen while the vehicle moves {moving}"
    obs, pred = d.get("observed_rate_rad_s"), d.get("predicted_rate_rad_s")
    if isinstance(obs, float) and isinstance(pred, float):
        return (f"camera: the image lines turn at {obs:+.3f} rad/s where the vehicle's own motion predicts "
                f"{pred:+.3f} rad/s ({d.get('unexplained_rad', 0.0):.2f} rad unexplained)")
    return "camera: the image does not move with the vehicle"


def explain_obstacle(alarm: Alarm) -> str:
    d = alarm.detail
    rng, ttc, closing, bearing = (d.get(k) for k in ("range_m", "time_to_collision_s", "closing_speed_m_s",
                                                      "bearing_rad"))
    text = f"{alarm.subject}: an echo at {rng:.1f} m" if isinstance(rng, float) else f"{alarm.subject}"
    if isinstance(bearing, float):
        text += f", bearing {math.degrees(bearing):+.0f} deg"
    if isinstance(ttc, float) and isinstance(closing, float):
        text += f", {ttc:.1f} s to collision at {closing:.2f} m/s"
    return text
