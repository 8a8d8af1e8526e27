"""The numbers the diagnostic agent checks: a field of a representation's value or of a sample (``'depth'``,
``'attitude.2'``), a least-squares slope, a value interpolated between two samples, a clipped CUSUM step, and
a value made fit for an event's data."""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any, Callable, Iterable

from eaauvs import Cusum

__all__ = ["getter", "field_value", "extract", "slope", "interpolate", "interpolate_between", "clipped", "json_safe"]


def _number(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    f = float(v)
    return f if math.isfinite(f) else None


@lru_cache(maxsize=256)
def getter(path: str) -> Callable[[Any], float | None]:
    """A reader of ``path`` ('depth', 'attitude.2') of a dict value or a message: None when absent or not a number."""
    parts = tuple(int(x) if x.isdigit() else x for x in path.split("."))
    if len(parts) == 1 and isinstance(parts[0], str):
        name = parts[0]

        def one(obj: Any) -> float | None:
            v = obj.get(name) if isinstance(obj, dict) else getattr(obj, name, None)
            return v if type(v) is float and math.isfinite(v) else _number(v)
        return one

    def walk(obj: Any) -> float | None:
        cur = obj
        for part in parts:
            if cur is None:
                return None
            if isinstance(part, int):
                cur = cur[part] if isinstance(cur, (tuple, list)) and part < len(cur) else None
            elif isinstance(cur, dict):
                cur = cur.get(part)
            else:
                cur = getattr(cur, part, None)
        return _number(cur)
    return walk


def field_value(value: dict[str, Any], name: str) -> float | None:
    """``extract(value, name)`` for a representation's value dict and a plain name, without the getter's lookup
    (the diagnostic reads its attitude fields at every sample)."""
    v = value.get(name)
    return v if type(v) is float and v - v == 0.0 else _number(v)


def extract(obj: Any, path: str) -> float | None:
    """``path`` of ``obj`` (see :func:`getter`)."""
    return getter(path)(obj)


def slope(points: Iterable[tuple[float, float]]) -> tuple[float, int, float] | None:
    """Least-squares slope of (t, v) points: (slope, count, span); None with fewer than 3 points."""
    pts = list(points)
    n = len(pts)
    if n < 3:
        return None
    tm = sum(t for t, _ in pts) / n
    vm = sum(v for _, v in pts) / n
    stt = sum((t - tm) ** 2 for t, _ in pts)
    if stt <= 0.0:
        return None
    return sum((t - tm) * (v - vm) for t, v in pts) / stt, n, pts[-1][0] - pts[0][0]


def interpolate(samples: list[tuple[float, float]], t: float, angular: bool = False) -> float | None:
    """The value at t from time-ordered (t, v) samples bracketing it (or the nearest after it)."""
    before = None
    for ts, v in samples:
        if ts > t:
            return interpolate_between(before, (ts, v), t, angular)
        before = (ts, v)
    return interpolate_between(before, None, t, angular)


def interpolate_between(before: tuple[float, float] | None, after: tuple[float, float] | None, t: float,
                        angular: bool = False) -> float | None:
    """:func:`interpolate` from the two samples that bracket t (as ``RepresentationDB.bracket`` gives them)."""
    if after is None:
        return before[1] if before is not None and abs(before[0] - t) < 1e-9 else None
    if before is None:
        return after[1]
    (t0, v0), (ts, v) = before, after
    dv = math.remainder(v - v0, math.tau) if angular else v - v0
    return v0 + dv * (t - t0) / (ts - t0)


def clipped(c: Cusum, residual: float) -> bool:
    """One CUSUM step, then clip both sums at twice the threshold so a fault that ends clears in bounded time."""
    c.sample(residual)
    c.high, c.low = min(c.high, 2.0 * c.h), min(c.low, 2.0 * c.h)
    return c.high > c.h or c.low > c.h


def json_safe(v: Any) -> Any:
    """``v`` for an event's data: a float that is not finite becomes None, a dict's keys strings."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {str(k): json_safe(x) for k, x in v.items()}
    return v
