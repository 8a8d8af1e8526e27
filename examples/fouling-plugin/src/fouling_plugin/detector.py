"""Fouling patches in the hull camera's frames: a perception agent on OpenCV.

Fouling (weed, slime, barnacles) on a painted plate is darker than the paint
and rough: its albedo varies from one texel to the next, where paint is
smooth and seams and welds are thin lines. Per frame
(:class:`eaauvs.CameraFrame` on ``sensor/camera``, grayscale):

1. **judged area**: the local mean B = Gaussian blur of the image (sigma
   ``window_sigma_px``) must lie within [``lit_dn``, ``saturated_dn``] (DN);
   darker pixels (the edge of the lamps' beam, a dark frame) and saturated
   ones say nothing and are left out of everything below;
2. **roughness**: the local coefficient of variation CV = sqrt(blur(I^2) - B^2)
   / B, which the lamps' gain and fall-off cancel. Paint reads the sensor
   noise (CV about 0.03 at 110 DN); fouling reads its grain (0.2 to 0.4);
3. **isotropy**: a seam, a butt or a weld is rough across but not along
   itself: its gradients share one direction. The structure tensor J =
   blur(grad I grad I^T) (sigma 2 ``window_sigma_px``) gives the coherence
   ((J_xx - J_yy)^2 + 4 J_xy^2) / (J_xx + J_yy)^2, 1 on a line, near 0 on
   grain; above ``max_coherence`` a pixel is a line, not fouling;
4. **mask**: rough and isotropic pixels, opened with a disc of ``open_px`` and
   closed with one of ``close_px``, holes filled, then eroded by 1.5 sigma:
   a window that straddles a patch's rim reads the step from paint to fouling
   as roughness, which would grow the patch by that much; connected
   components smaller than ``min_area_frac`` of the judged area are dropped.

Value::

    coverage         fouled fraction of the lit area (0 to 1)
    patches          number of components kept
    largest_frac     the largest one's area over the lit area
    centroid_x_frac  its centroid, in fractions of the width and height (0 at the
    centroid_y_frac  left and top), or None without a patch
    lit_frac         lit fraction of the image

Confidence, earned from the frame itself and its predecessor, the product of

    c_light = min(1, lit_frac / min_lit_frac)          enough of the plate is lit to judge
    c_clean = 1 - exp(-(thr / cv_clean - 1) / k)        the unfouled area's roughness (its median, away
                                                       from the patches' rims) is
                                                       well below the threshold: noise, turbidity or a
                                                       noise burst bring it close, and the call is doubtful
    c_foul  = 1 - exp(-(cv_foul / thr - 1) / k)         with patches: their median roughness is well above
    c_track = exp(-(dc / coherence_tolerance)^2 / 2)   agreement of the coverage with the previous frame's
                                                       (dc; a patch comes into view gradually), 1/2 for the
                                                       first frame

(k = ``margin_softness``), so a clean, well-lit frame that agrees with its
predecessor scores near 1, a dark or noisy one near 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from pydantic import Field, PositiveFloat, PositiveInt

from eaauvs import CameraFrame, PerceptionAgent, PerceptionParams

__all__ = ["FoulingDetector", "FoulingDetectorParams", "FoulingPipeline", "FoulingResult", "KIND"]

KIND = "fouling"
FIRST_FRAME_TRACK = 0.5  # c_track without a previous frame: not yet confirmed
RIM_SIGMAS = 1.5  # how far beyond a patch's rim its step reads as roughness, in window sigmas
REFERENCE_WIDTH_PX = 320  # the pixel sizes below are at this width, and scale with the image's


def _cv2() -> Any:
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError("the fouling detector needs OpenCV: pip install opencv-python-headless") from exc
    return cv2


def _fill_holes(mask: np.ndarray) -> np.ndarray:
    """``mask`` (uint8, 255 set) with every region it encloses set too."""
    cv2 = _cv2()
    h, w = mask.shape
    outside = np.zeros((h + 2, w + 2), np.uint8)
    outside[1:-1, 1:-1] = mask
    cv2.floodFill(outside, None, (0, 0), 128)  # the background reachable from the border
    return np.where(outside[1:-1, 1:-1] == 128, 0, 255).astype(np.uint8)


class FoulingDetectorParams(PerceptionParams):
    window_sigma_px: PositiveFloat = Field(3.0, description="px (at 320 px wide), the local statistics' scale")
    lit_dn: PositiveFloat = Field(25.0, lt=255.0, description="DN; a darker local mean is not judged")
    saturated_dn: PositiveFloat = Field(245.0, le=255.0, description="DN; a brighter local mean is not judged")
    max_coherence: float = Field(0.5, gt=0.0, lt=1.0, description="gradient coherence above which it is a line")
    cv_threshold: PositiveFloat = Field(0.12, description="local coefficient of variation above which it is rough")
    open_px: PositiveInt = Field(9, description="px (at 320 px wide), the disc that opens the mask")
    close_px: PositiveInt = Field(15, description="px (at 320 px wide), the disc that closes it")
    min_area_frac: PositiveFloat = Field(0.01, lt=1.0, description="of the lit area, the smallest patch kept")
    min_lit_frac: PositiveFloat = Field(0.3, le=1.0, description="lit fraction of the image for full confidence")
    margin_softness: PositiveFloat = Field(0.5, description="k of c_clean and c_foul")
    coherence_tolerance: PositiveFloat = Field(0.1, description="coverage change between frames for "
                                                                "exp(-1/2) of c_track")


@dataclass(frozen=True)
class FoulingResult:
    value: dict[str, Any]
    confidence: float
    mask: np.ndarray  # uint8, 255 where fouled


class FoulingPipeline:
    """The per-frame computation (see the module); holds the previous coverage for c_track."""

    def __init__(self, params: FoulingDetectorParams | None = None) -> None:
        self.p = params or FoulingDetectorParams()
        self.previous: float | None = None
        self._kernels: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, float]] = {}

    def _shapes(self, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        if width not in self._kernels:
            cv2 = _cv2()
            s = width / REFERENCE_WIDTH_PX

            def disc(px: int) -> np.ndarray:
                n = max(1, round(px * s)) | 1
                return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (n, n))

            sigma = self.p.window_sigma_px * s
            self._kernels[width] = (disc(self.p.open_px), disc(self.p.close_px), disc(2 * round(RIM_SIGMAS * sigma) + 1),
                                    sigma)
        return self._kernels[width]

    def evaluate(self, img: np.ndarray) -> FoulingResult:
        cv2 = _cv2()
        p = self.p
        opening, closing, rim, sigma = self._shapes(img.shape[1])
        f = img.astype(np.float32)
        mean = cv2.GaussianBlur(f, (0, 0), sigma)
        mean_sq = cv2.GaussianBlur(f * f, (0, 0), sigma)
        lit = (mean >= p.lit_dn) & (mean <= p.saturated_dn)
        cv = np.sqrt(np.maximum(mean_sq - mean * mean, 0.0)) / np.maximum(mean, 1.0)
        gx = cv2.Sobel(f, cv2.CV_32F, 1, 0, ksize=3)
        gy = cv2.Sobel(f, cv2.CV_32F, 0, 1, ksize=3)
        jxx = cv2.GaussianBlur(gx * gx, (0, 0), 2.0 * sigma)
        jyy = cv2.GaussianBlur(gy * gy, (0, 0), 2.0 * sigma)
        jxy = cv2.GaussianBlur(gx * gy, (0, 0), 2.0 * sigma)
        coherence = ((jxx - jyy) ** 2 + 4.0 * jxy * jxy) / np.maximum((jxx + jyy) ** 2, 1e-6)
        rough = ((cv > p.cv_threshold) & (coherence < p.max_coherence) & lit).astype(np.uint8) * 255
        rough = cv2.morphologyEx(rough, cv2.MORPH_OPEN, opening)
        rough = cv2.morphologyEx(rough, cv2.MORPH_CLOSE, closing)
        rough = cv2.erode(_fill_holes(rough), rim)
        rough[~lit] = 0
        lit_area = int(lit.sum())
        lit_frac = lit_area / lit.size
        count, labels, stats, centroids = cv2.connectedComponentsWithStats(rough, connectivity=8)
        min_area = p.min_area_frac * max(lit_area, 1)
        kept = [i for i in range(1, count) if stats[i, cv2.CC_STAT_AREA] >= min_area]
        mask = np.isin(labels, kept).astype(np.uint8) * 255 if kept else np.zeros_like(rough)
        fouled = mask > 0
        area = int(fouled.sum())
        coverage = area / lit_area if lit_area else 0.0
        value: dict[str, Any] = {"coverage": coverage, "patches": len(kept), "largest_frac": 0.0,
                                 "centroid_x_frac": None, "centroid_y_frac": None, "lit_frac": lit_frac}
        if kept:
            big = max(kept, key=lambda i: stats[i, cv2.CC_STAT_AREA])
            value["largest_frac"] = float(stats[big, cv2.CC_STAT_AREA]) / lit_area
            value["centroid_x_frac"] = float(centroids[big][0]) / img.shape[1]
            value["centroid_y_frac"] = float(centroids[big][1]) / img.shape[0]
        clean = lit & (cv2.dilate(mask, closing) == 0)  # away from the patches' rims
        k = p.margin_softness
        c_light = min(1.0, lit_frac / p.min_lit_frac)
        cv_clean = float(np.median(cv[clean])) if clean.any() else p.cv_threshold
        c_clean = max(0.0, 1.0 - math.exp(-(p.cv_threshold / max(cv_clean, 1e-6) - 1.0) / k))
        c_foul = 1.0
        if kept:
            cv_foul = float(np.median(cv[fouled]))
            c_foul = max(0.0, 1.0 - math.exp(-(cv_foul / p.cv_threshold - 1.0) / k))
        if self.previous is None or not lit_area:
            c_track = FIRST_FRAME_TRACK
        else:
            c_track = math.exp(-0.5 * ((coverage - self.previous) / p.coherence_tolerance) ** 2)
        self.previous = coverage if lit_area else None
        confidence = c_light * c_clean * c_foul * c_track
        value.update(c_light=c_light, c_clean=c_clean, c_foul=c_foul, c_track=c_track)
        return FoulingResult(value, min(1.0, max(0.0, confidence)), mask)


class FoulingDetector(PerceptionAgent):
    """Finds fouling patches in the hull camera's frames; writes 'fouling' {coverage, patches, ...}."""

    Params = FoulingDetectorParams
    kinds = (KIND,)
    sensor = "camera"
    sample_model = CameraFrame
    cost_s: ClassVar[float] = 2e-3  # s of one core per 320 x 240 frame (two blurs, two morphologies, labels)

    async def prepare(self) -> None:
        self.pipeline = FoulingPipeline(self.params)

    def on_sample(self, sample: CameraFrame) -> None:
        try:
            img = sample.decode()
        except ValueError as exc:
            self.discarded += 1
            self.ctx.event("sensor.undecodable", f"{self.ctx.name}: {exc}", "warning", agent=self.ctx.name)
            return
        r = self.pipeline.evaluate(img)
        self.ctx.represent(KIND, r.value, r.confidence)
