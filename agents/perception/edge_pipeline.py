"""The hull-edge pipeline: a camera frame to the seams, butts and welds of a plate as lines in the image.

The seed's example of a perception model (section 4): "for a visual behaviour
around the hull of a boat, the representation may be restricted to edge
coordinates detected in the image". Each :class:`~eaauvs._sensor_messages.CameraFrame`
on ``sensor/camera`` becomes a ``hull_edges`` representation; the agent
(:mod:`agents.perception.camera_edges`) runs this pipeline, and the benchmark
and the tests call it directly, without the runtime.

Pipeline (OpenCV, per frame):

1. decode; brightness = mean intensity (DN). A frame whose lighting factor
   (below) is 0 stops here: "too dark" (the ``dark`` fault, lamps off), or
   "too bright".
2. Gaussian blur (``blur_sigma_px`` at 320 px wide, scaled with the width),
   then a normalisation: the generalised Anscombe transform
   ``s = sqrt(I + a)`` (a LUT) makes the shot-plus-read noise about equal in
   the dim far part of the image and in the lamps' bright spot.
3. Canny on the Sobel derivatives of ``s``, its thresholds adapted to the
   image: ``high = max(canny_k * median(|dx| + |dy|), 8 canny_floor)``,
   ``low = canny_low_ratio * high``. Edges are a small fraction of the pixels,
   so the median is the noise (and paint) level: a turbid, dim or noisy frame
   gets higher thresholds, a clean one lower.
4. Probabilistic Hough (``HoughLinesP``), its vote threshold, minimum length
   and gap in fractions of the image size.
5. Merge near-collinear segments (within ``merge_angle_deg`` and
   ``merge_distance_frac`` of the image width) into lines: a seam groove's
   two edges and a weld's crest and shadow become one line. A line's support
   is its segments' total length; the ``max_lines`` strongest are kept.

Value (restricted to edge coordinates, as the seed says)::

    lines              [[x1, y1, x2, y2], ...]  pixels, strongest first
    angles             [a, ...]  rad, atan2(dy, dx) folded to [-pi/2, pi/2)
                       (image axes: x right, y down). Lines are axial: compare
                       modulo pi; a near-vertical line may flip between -pi/2
                       and pi/2 from frame to frame, and its offset's sign with it
    count              number of lines
    dominant_angle     angle of the strongest line, or None
    lateral_offset_px  signed distance from the principal point (cx, cy) to the
                       strongest line along n = (-sin a, cos a): positive when
                       the line is below the centre (for a horizontal line), or None
    contrast           edge contrast, 1/px: the mean over the Canny edge pixels of
                       |grad B| / B, B the blurred image (at an edge, the mean of
                       its two sides); the lamps' gain cancels, the veil of
                       backscatter (turbidity, distance) lowers it
    brightness         mean intensity, DN (0-255)
    coherence          agreement with the previous frame (below), or None

Temporal coherence. Lines (a, d) = (angle, offset) of two frames dt apart
agree by ``exp(-((da / tol_a)^2 + (dd / tol_d)^2) / 2)``, da the angle
difference modulo pi (the offset's sign flipped with the fold), dd the
offset difference, against what the vehicle can move in dt::

    tol_a = coherence_angle_noise_rad + max_angle_rate_rad_s * dt
    tol_d = (coherence_offset_noise_frac + max_image_speed_frac_per_s * dt) * width

The coherence is the best agreement of the previous frame's strongest line
with one of this frame's lines, or of this frame's strongest line with one
of the previous frame's (a seam leaving the view hands over to the next).
A longer gap tolerates a larger change; no previous line, or dt outside
(0, coherence_max_gap_s], gives None. Seams are periodic: a jump by exactly
one seam spacing is not detected (aliasing).

Confidence: a weighted product of evaluation factors, each in [0, 1]::

    C = prod_i f_i ** w_i          (``weights``, default 1: the plain product;
                                    all 1/n would make it the geometric mean)

- lighting   ramp(brightness; dark_dn -> lit_dn) * ramp(bright_dn <- saturated_dn)
             * ramp(lights_level; lights_off -> lights_full);
- contrast   c^2 / (c^2 + contrast_half^2), c = the value's ``contrast``;
- count      0 without a line, min(1, max_segments / segments) beyond a clutter;
- parallel   1 - V, V the length-weighted circular variance of the lines' angles
             folded modulo 90 deg (seams and butts are perpendicular on the plate),
             i.e. the mean resultant length of exp(4 i a);
- coherence  the value's ``coherence`` (left out when None: the first frame).

Any factor at 0 makes C = 0. A frame with no usable light is published with
``valid=False`` and reason "too dark" ("too bright" when saturated), one
without a line with ``valid=False`` and "no lines".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies
from pydantic import Field, NonNegativeFloat, PositiveFloat, PositiveInt, model_validator

from eaauvs import CameraFrame, PerceptionParams

__all__ = ["CameraEdgesParams", "EdgePipeline", "EdgeResult", "Line", "merge_segments"]

EPS_DN = 1.0  # DN added to the local mean in the edge contrast, so a black pixel does not divide by zero


def _cv2() -> Any:
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError("the camera-edges agent needs OpenCV: pip install opencv-python-headless") from exc
    return cv2


class CameraEdgesParams(PerceptionParams):
    # -- detection
    blur_sigma_px: PositiveFloat = Field(1.2, description="Gaussian blur before the gradients, px (at 320 wide; "
                                         "scaled with the width)")
    anscombe_offset_dn: NonNegativeFloat = Field(40.0, description="DN; a in the variance-stabilising "
                                                 "sqrt(I + a), about read noise^2 / shot-noise gain")
    canny_k: PositiveFloat = Field(4.0, description="Canny high threshold / median |dx| + |dy|")
    canny_floor: PositiveFloat = Field(2.0, description="DN/px of the stabilised image; the lowest Canny high "
                                       "threshold")
    canny_low_ratio: float = Field(0.4, gt=0.0, lt=1.0, description="Canny low / high threshold")
    hough_threshold_frac: PositiveFloat = Field(0.12, description="Hough votes, fraction of min(width, height)")
    min_line_frac: PositiveFloat = Field(0.2, description="shortest segment, fraction of min(width, height)")
    max_gap_frac: PositiveFloat = Field(0.04, description="largest gap bridged in a segment, fraction of the width")
    merge_angle_deg: PositiveFloat = Field(4.0, description="segments within this angle may be one line, deg")
    merge_distance_frac: PositiveFloat = Field(0.06, description="... and within this distance, fraction of width")
    max_lines: PositiveInt = Field(8, le=64, description="lines kept in the value, strongest first")
    # -- evaluation
    dark_dn: float = Field(12.0, ge=0.0, le=255.0, description="mean DN at or below which the frame is too dark")
    lit_dn: float = Field(40.0, ge=0.0, le=255.0, description="mean DN from which the lighting factor is 1")
    bright_dn: float = Field(225.0, ge=0.0, le=255.0, description="mean DN up to which the lighting factor is 1")
    saturated_dn: float = Field(250.0, ge=0.0, le=255.0, description="mean DN at which the frame is too bright")
    lights_off: float = Field(0.02, ge=0.0, le=1.0, description="lamp level at or below which the lamps are off")
    lights_full: float = Field(0.2, ge=0.0, le=1.0, description="lamp level from which the lighting factor is 1")
    contrast_half: PositiveFloat = Field(0.04, description="1/px; edge contrast at which its factor is 1/2")
    max_segments: PositiveInt = Field(60, description="Hough segments beyond which the image is clutter")
    coherence_angle_noise_rad: PositiveFloat = Field(0.02, description="rad; angle jitter between frames")
    coherence_offset_noise_frac: PositiveFloat = Field(0.01, description="offset jitter, fraction of the width")
    max_angle_rate_rad_s: PositiveFloat = Field(0.5, description="rad/s; fastest plausible turn of the lines")
    max_image_speed_frac_per_s: PositiveFloat = Field(
        1.0, description="widths/s; fastest plausible line motion (the Searazor climbing at 0.3 m/s moves the "
        "seams by about 0.6 widths/s)")
    coherence_max_gap_s: PositiveFloat = Field(2.0, description="s; older previous frames are not compared")
    weights: dict[str, float] = Field(
        default_factory=lambda: {"lighting": 1.0, "contrast": 1.0, "count": 1.0, "parallel": 1.0, "coherence": 1.0},
        description="exponents of the factors in the confidence product; 0 leaves a factor out")
    # -- context
    context_max_age_s: PositiveFloat = Field(1.0, description="s; older navigation/attitude/depth are not attached")

    @model_validator(mode="after")
    def _check(self) -> "CameraEdgesParams":
        if not self.dark_dn < self.lit_dn <= self.bright_dn < self.saturated_dn:
            raise ValueError("need dark_dn < lit_dn <= bright_dn < saturated_dn")
        if not self.lights_off < self.lights_full:
            raise ValueError("need lights_off < lights_full")
        unknown = set(self.weights) - set(FACTORS)
        if unknown:
            raise ValueError(f"unknown confidence factors {sorted(unknown)}; expected some of {list(FACTORS)}")
        if any(not (w >= 0.0 and math.isfinite(w)) for w in self.weights.values()):
            raise ValueError("confidence weights must be finite and non-negative")
        return self


FACTORS = ("lighting", "contrast", "count", "parallel", "coherence")


@dataclass(frozen=True)
class Line:
    """A merged line: endpoints (px), angle (rad, [-pi/2, pi/2)), offset from the centre (px), support (px)."""

    x1: float
    y1: float
    x2: float
    y2: float
    angle: float
    offset: float
    support: float


@dataclass
class EdgeResult:
    """What one frame gave: the representation's value, confidence, verdict, and the factors."""

    t: float
    value: dict[str, Any]
    confidence: float
    valid: bool
    reason: str
    factors: dict[str, float] = field(default_factory=dict)
    lines: list[Line] = field(default_factory=list)
    segments: int = 0


@njit(cache=True)
def _gradient_level(dx: np.ndarray, dy: np.ndarray, work: np.ndarray) -> float:
    """The median of ``cv2.add(cv2.convertScaleAbs(dx), cv2.convertScaleAbs(dy))`` (each |.| saturated to 255,
    the sum too) from its histogram: the first DN at which the running count reaches half the pixels.
    ``work``: room for the uint8 sums (as many as pixels); the histogram is counted four ways, so that
    repeated values do not wait on each other."""
    n = dx.size
    a = dx.reshape(n)
    b = dy.reshape(n)
    for k in range(n):
        x = np.int32(a[k])
        y = np.int32(b[k])
        x = -x if x < 0 else x
        y = -y if y < 0 else y
        x = 255 if x > 255 else x
        y = 255 if y > 255 else y
        z = x + y
        work[k] = 255 if z > 255 else z
    hist = np.zeros((4, 256), np.int64)
    m = n - n % 4
    for k in range(0, m, 4):
        hist[0, work[k]] += 1
        hist[1, work[k + 1]] += 1
        hist[2, work[k + 2]] += 1
        hist[3, work[k + 3]] += 1
    for k in range(m, n):
        hist[0, work[k]] += 1
    half = 0.5 * n
    acc = 0
    for k in range(256):
        acc += hist[0, k] + hist[1, k] + hist[2, k] + hist[3, k]
        if acc >= half:
            return float(k)
    return 256.0


@njit(cache=True)
def _contrast_at(blur: np.ndarray, i: int, j: int, eps: np.float32) -> np.float32:
    """|grad B| / (2 (B + eps)) at pixel (i, j) of the blurred image B (central differences), 1/px."""
    gx = float(blur[i, j + 1]) - float(blur[i, j - 1])
    gy = float(blur[i + 1, j]) - float(blur[i - 1, j])
    g = np.float32(math.sqrt(gx * gx + gy * gy))
    return (np.float32(0.5) * g) / (np.float32(blur[i, j]) + eps)


@njit(cache=True)
def _edge_contrasts(edges: np.ndarray, blur: np.ndarray, eps: np.float32, out: np.ndarray) -> int:
    """|grad B| / (2 (B + eps)) at every edge pixel off the border, row by row (``cv2.findNonZero``'s order),
    in float32 as numpy computes it (hypot of small integers: the float32 of the float64 root); into ``out``,
    returns how many. ``edges`` (C-contiguous) is read eight pixels at a time as one 64-bit word: edges are a
    few percent of the pixels, so most words are zero and skipped whole (about 4x faster than pixel by pixel
    on a hull frame)."""
    rows, cols = edges.shape
    flat = edges.reshape(edges.size)
    total = flat.size
    m = total - total % 8
    words = flat[:m].view(np.uint64)
    n = 0
    for q in range(words.size):
        if words[q] == 0:
            continue
        p = 8 * q
        i = p // cols  # the word's first pixel, then stepped along (a word may wrap onto the next row)
        j = p - i * cols
        for p in range(8 * q, 8 * q + 8):
            if flat[p] != 0 and 1 <= i < rows - 1 and 1 <= j < cols - 1:
                out[n] = _contrast_at(blur, i, j, eps)
                n += 1
            j += 1
            if j == cols:
                i += 1
                j = 0
    for p in range(m, total):  # the last total % 8 pixels
        if flat[p] != 0:
            i = p // cols
            j = p - i * cols
            if 1 <= i < rows - 1 and 1 <= j < cols - 1:
                out[n] = _contrast_at(blur, i, j, eps)
                n += 1
    return n


def _ramp(x: float, lo: float, hi: float) -> float:
    """0 at or below lo, 1 at or above hi, linear between."""
    return min(1.0, max(0.0, (x - lo) / (hi - lo)))


def _fold(a: float) -> float:
    """An axial angle folded to [-pi/2, pi/2)."""
    return (a + 0.5 * math.pi) % math.pi - 0.5 * math.pi


def _axial_diff(a: float, d: float, a_ref: float, d_ref: float) -> tuple[float, float]:
    """(angle, offset) differences of line (a, d) from (a_ref, d_ref), the angle modulo pi."""
    diff = a - a_ref
    k = round(diff / math.pi)
    if k % 2:
        d = -d  # folding by pi reverses the normal, hence the offset's sign
    return diff - k * math.pi, d - d_ref


def merge_segments(segments: np.ndarray, cx: float, cy: float, angle_tol: float, dist_tol: float) -> list[Line]:
    """Greedy merge of Hough segments (N x 4) into lines, longest segments first; strongest line first."""
    if len(segments) == 0:
        return []
    seg = segments.astype(np.float64)
    dx, dy = seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]
    length = np.hypot(dx, dy)
    order = np.argsort(-length)
    # Python floats from here on (the same values and operations as on numpy's float64 scalars, faster)
    ends_all, dxs, dys, lengths = seg.tolist(), dx.tolist(), dy.tolist(), length.tolist()
    # clusters: [sum of w*cos 2a, sum of w*sin 2a, a, offset (w-averaged), weight, endpoints list]
    clusters: list[list[Any]] = []
    for i in order.tolist():
        x1, y1, x2, y2 = ends_all[i]
        a = _fold(math.atan2(dys[i], dxs[i]))
        w = lengths[i]
        mx, my = 0.5 * (x1 + x2) - cx, 0.5 * (y1 + y2) - cy
        for c in clusters:
            da = abs(_fold(a - c[2]))
            if da > angle_tol:
                continue
            ca = c[2]
            d = -mx * math.sin(ca) + my * math.cos(ca)  # this segment's midpoint against the cluster's line
            if abs(d - c[3]) > dist_tol:
                continue
            c[0] += w * math.cos(2.0 * a)
            c[1] += w * math.sin(2.0 * a)
            c[2] = _fold(0.5 * math.atan2(c[1], c[0]))
            c[3] = (c[3] * c[4] + d * w) / (c[4] + w)
            c[4] += w
            c[5].append((x1, y1, x2, y2))
            break
        else:
            clusters.append([w * math.cos(2.0 * a), w * math.sin(2.0 * a), a,
                             -mx * math.sin(a) + my * math.cos(a), w, [(x1, y1, x2, y2)]])
    lines = []
    for _, _, a, d, w, ends in clusters:
        ux, uy = math.cos(a), math.sin(a)
        px, py = cx - d * math.sin(a), cy + d * math.cos(a)  # the foot of the centre on the line
        s = [((x - cx) * ux + (y - cy) * uy) for e in ends for x, y in ((e[0], e[1]), (e[2], e[3]))]
        s0, s1 = min(s), max(s)
        lines.append(Line(px + s0 * ux, py + s0 * uy, px + s1 * ux, py + s1 * uy, a, d, w))
    lines.sort(key=lambda ln: -ln.support)
    return lines


class EdgePipeline:
    """Frame -> value, confidence and verdict; it remembers the previous frame's strongest line.

    Usable without the runtime (the benchmark and the tests call it directly).
    """

    def __init__(self, params: CameraEdgesParams | None = None) -> None:
        self.params = params or CameraEdgesParams()
        # the previous frame: its time and its lines' (angle, offset), strongest first
        self.previous: tuple[float, list[tuple[float, float]]] | None = None
        self._lut_for: float | None = None
        self._lut_table = np.arange(256, dtype=np.uint8)
        self._sums = np.empty(0, np.uint8)  # |dx| + |dy| per pixel
        self._contrasts = np.empty(0, np.float32)  # the edge pixels' contrasts

    def reset(self) -> None:
        self.previous = None

    # -- detection ----------------------------------------------------------------------------

    def detect(self, img: np.ndarray) -> tuple[list[Line], int, float]:
        """(lines, number of Hough segments, edge contrast) of a uint8 image; the centre is the image's."""
        h, w = img.shape
        return self._detect(img, 0.5 * (w - 1), 0.5 * (h - 1))

    def _detect(self, img: np.ndarray, cx: float, cy: float) -> tuple[list[Line], int, float]:
        cv2 = _cv2()
        p = self.params
        h, w = img.shape
        scale = w / 320.0
        sigma = p.blur_sigma_px * scale
        k = 2 * int(math.ceil(2.5 * sigma)) + 1
        blur = cv2.GaussianBlur(img, (k, k), sigma)
        # variance-stabilised copy: the noise is about the same in the dark and the bright parts
        stable = cv2.LUT(blur, self._lut())
        dx = cv2.Sobel(stable, cv2.CV_16S, 1, 0, ksize=3)
        dy = cv2.Sobel(stable, cv2.CV_16S, 0, 1, ksize=3)
        if self._sums.size < h * w:  # work arrays, reused
            self._sums = np.empty(h * w, np.uint8)
            self._contrasts = np.empty(h * w, np.float32)
        level = _gradient_level(dx, dy, self._sums)  # the median of |dx| + |dy|, 8x DN/px: the noise
        high = max(p.canny_k * level, 8.0 * p.canny_floor)
        edges = cv2.Canny(dx, dy, p.canny_low_ratio * high, high, L2gradient=True)
        contrast = 0.0
        n = _edge_contrasts(edges, blur, np.float32(EPS_DN), self._contrasts)
        if n:
            contrast = float(np.mean(self._contrasts[:n]))  # numpy's float32 mean, as over the gathered pixels
        short = min(w, h)
        segs = cv2.HoughLinesP(edges, 1.0, math.pi / 180.0, threshold=max(2, int(p.hough_threshold_frac * short)),
                               minLineLength=p.min_line_frac * short, maxLineGap=p.max_gap_frac * w)
        segments = np.zeros((0, 4)) if segs is None else segs.reshape(-1, 4)
        lines = merge_segments(segments, cx, cy, math.radians(p.merge_angle_deg), p.merge_distance_frac * w)
        return lines, len(segments), contrast

    def _lut(self) -> np.ndarray:
        """Generalised Anscombe transform, 0-255 to 0-255: s = sqrt(I + a), a = read^2 / shot gain."""
        a = self.params.anscombe_offset_dn
        if self._lut_for != a:
            i = np.arange(256, dtype=np.float64)
            s = (np.sqrt(i + a) - math.sqrt(a)) / (math.sqrt(255.0 + a) - math.sqrt(a))
            self._lut_table = np.clip(np.round(255.0 * s), 0, 255).astype(np.uint8)
            self._lut_for = a
        return self._lut_table

    # -- evaluation ---------------------------------------------------------------------------

    def _coherence(self, t: float, lines: list[Line], width: int) -> float | None:
        """How well this frame's strongest line and the previous frame's agree, given the time between."""
        p = self.params
        if self.previous is None or not lines:
            return None
        t_p, before = self.previous
        dt = t - t_p
        if not 0.0 < dt <= p.coherence_max_gap_s:
            return None
        tol_a = p.coherence_angle_noise_rad + p.max_angle_rate_rad_s * dt
        tol_d = (p.coherence_offset_noise_frac + p.max_image_speed_frac_per_s * dt) * width

        def agreement(line: tuple[float, float], others: list[tuple[float, float]]) -> float:
            best = 0.0
            for a, d in others:
                da, dd = _axial_diff(a, d, line[0], line[1])
                best = max(best, math.exp(-0.5 * ((da / tol_a) ** 2 + (dd / tol_d) ** 2)))
            return best

        now = [(ln.angle, ln.offset) for ln in lines]
        # the previous strongest line still here, or this strongest line already there (the old one left)
        return max(agreement(before[0], now), agreement(now[0], before))

    def _confidence(self, factors: dict[str, float]) -> float:
        """C = prod_i f_i ** w_i (weights 1: the product; all 1/n: the geometric mean)."""
        weights = self.params.weights
        acc = 0.0
        for name, f in factors.items():
            wk = weights.get(name, 0.0)
            if wk == 0.0:
                continue
            if f <= 0.0:
                return 0.0
            acc += wk * math.log(f)
        return min(1.0, max(0.0, math.exp(acc)))

    def lighting(self, brightness: float, lights_level: float) -> float:
        p = self.params
        return (_ramp(brightness, p.dark_dn, p.lit_dn) * (1.0 - _ramp(brightness, p.bright_dn, p.saturated_dn))
                * _ramp(lights_level, p.lights_off, p.lights_full))

    def process(self, frame: CameraFrame) -> EdgeResult:
        """Decode, detect and evaluate one frame."""
        return self.evaluate(frame.decode(), frame.t, frame.cx, frame.cy, frame.lights_level)

    def evaluate(self, img: np.ndarray, t: float, cx: float, cy: float, lights_level: float = 1.0) -> EdgeResult:
        p = self.params
        h, w = img.shape
        if img.dtype == np.uint8 and img.size:  # img.mean(): its float64 sum of integers is exact, as this one
            brightness = _cv2().sumElems(img)[0] / img.size
        else:
            brightness = float(img.mean())
        lighting = self.lighting(brightness, lights_level)
        if lighting <= 0.0:
            reason = "too bright" if brightness >= p.saturated_dn else "too dark"
            value = self._value([], brightness, 0.0, None)
            self.previous = None  # nothing to be coherent with after a blackout
            return EdgeResult(t, value, 0.0, False, reason, {"lighting": 0.0})
        lines, n_segments, contrast = self._detect(img, cx, cy)
        coherence = self._coherence(t, lines, w)
        factors = {
            "lighting": lighting,
            "contrast": contrast * contrast / (contrast * contrast + p.contrast_half ** 2),
            "count": 0.0 if not lines else min(1.0, p.max_segments / n_segments),
            "parallel": self._parallel(lines),
        }
        if coherence is not None:
            factors["coherence"] = coherence
        confidence = self._confidence(factors)
        value = self._value(lines[:p.max_lines], brightness, contrast, coherence)
        if lines:
            self.previous = (t, [(ln.angle, ln.offset) for ln in lines[:p.max_lines]])
            valid, reason = True, ""
        else:
            valid, reason = False, "no lines"
        return EdgeResult(t, value, confidence, valid, reason, factors, lines, n_segments)

    @staticmethod
    def _parallel(lines: list[Line]) -> float:
        """1 - circular variance of the angles modulo 90 deg, weighted by support."""
        if not lines:
            return 0.0
        sw = sum(ln.support for ln in lines)
        c = sum(ln.support * math.cos(4.0 * ln.angle) for ln in lines) / sw
        s = sum(ln.support * math.sin(4.0 * ln.angle) for ln in lines) / sw
        return math.hypot(c, s)

    @staticmethod
    def _value(lines: list[Line], brightness: float, contrast: float, coherence: float | None) -> dict[str, Any]:
        first = lines[0] if lines else None
        return {
            "lines": [[round(ln.x1, 1), round(ln.y1, 1), round(ln.x2, 1), round(ln.y2, 1)] for ln in lines],
            "angles": [ln.angle for ln in lines],  # not rounded: rounding could leave [-pi/2, pi/2)
            "count": len(lines),
            "dominant_angle": None if first is None else first.angle,
            "lateral_offset_px": None if first is None else round(first.offset, 2),
            "contrast": round(contrast, 5),
            "brightness": round(brightness, 2),
            "coherence": None if coherence is None else round(coherence, 4),
        }
