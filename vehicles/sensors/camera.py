"""A grayscale camera with its own lamps, looking at the hull (or the sea floor).

Scene. The hull (``env.hull``) is taken as a plane: a ``PlateHull`` exactly,
a curved hull by its tangent plane under the camera. On it lies a
procedural, periodic texture (``HullTexture``, seeded): paint with slow
mottling; plate seams (lines of constant v, every ``seam_spacing_m``) and
butts (constant u, every ``butt_spacing_m``) as dark grooves; a raised weld
bead mid-way between butts, a bright crest beside its dark shadow; fouling
as noisy blobs covering ``fouling_fraction`` of the surface, and as discs
where a mission declares them (``fouling_patches``). Plane axes:
e_u = n x z_NED normalised (horizontal; east when the normal is
horizontal or vertical), e_v = n x e_u (up the slope), so seams are
horizontal on a wall. Without a hull the sea floor (``env.bottom_depth``)
is rendered with a seamless texture; without either, only water.

Camera. A pinhole (square pixels, ``hfov_deg``) at the vehicle's position
plus ``position_body_m``, its optical axis along ``direction_body``, image
down along body z (or, for a camera looking along body z, image up along
body x). A plane seen by a pinhole is a homography: with plane point o,
normal n (towards the water), camera centre C at height h = n.(C - o) and
camera-to-NED rotation R_nc, the plane coordinates of pixel (x, y) are
(U/W, V/W) with

    (U, V, W)^T = A R_nc K^-1 (x, y, 1)^T,
    A = [e_u^T - (e_u.(C - o)) n^T / h;  e_v^T - (e_v.(C - o)) n^T / h;  -n^T / h],

so the albedo is one ``cv2.warpPerspective`` of the texture tile (a mipmap
level chosen from the pixel footprint, ``BORDER_WRAP`` for the period).

Light (a Jaffe-McGlamery single-scattering simplification, lamps at the
camera). With range r = h |K^-1 x| / (-n . R_nc K^-1 x), incidence
cos i = h / r, spotlight s(theta) = exp(-ln 2 (theta / theta_half)^2) and
beam attenuation c = c_0 + k_NTU * turbidity (1/m, a linear fit to be
calibrated per site) over the lamp-surface-camera path 2r:

    DN = black + 255 g L s(theta) [rho cos i exp(-2 c r) / r^2 + B (1 - exp(-2 c r))] + noise,

with L the lamp level, rho the albedo, B = b_NTU * turbidity the
backscatter (veiling light from the particles, which is what lowers the
contrast with turbidity and distance), noise of variance
read^2 + k_shot * signal, and g the exposure gain: fixed, or (auto
exposure, the default) chosen within its limits so that the centre of the
image averages a target; it restores brightness, not contrast. The ``dark``
fault sets L to ``dark_lights`` (about 0): the image is black noise. Because
an image is not a number, the camera applies the numeric faults itself
(``fields`` is empty): ``bias`` and ``drift`` add DN, ``spike`` is one
bright frame, ``noise_burst`` adds noise of std ``magnitude`` DN.
"""

from __future__ import annotations

import base64
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, ClassVar, Literal

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies
from pydantic import Field, NonNegativeFloat, PositiveFloat, PositiveInt, model_validator

from eaauvs import FAULT_TYPES, ActiveFault, CameraFrame, Params, PlateHull, Sensor, SensorParams

__all__ = ["Camera", "CameraParams", "FoulingPatch", "HullTexture", "Texture", "make_texture", "camera_rotation", "encode_image",
           "Plane", "scene_plane", "SEA_FLOOR"]

TILE_MULTIPLE = 16  # tile sides in texels are multiples of this, so 4 halvings stay periodic
MIN_MIP_SIDE = 32
WELD_CREST_GAIN = 1.7  # albedo factors either side of a weld bead's crest line
WELD_SHADOW_GAIN = 0.35
MOTTLING = 0.08  # relative albedo variation of the paint
FOULING_GRAIN = 0.35  # relative albedo variation inside fouling
FOULING_SCALE_M = 0.25  # blob size
MOTTLING_SCALE_M = 0.6
PARALLEL_EPS = 1e-6
FAR_M = 1e6  # the range given to rays that see nothing


def _cv2() -> Any:
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError("the camera model needs OpenCV: pip install opencv-python-headless") from exc
    return cv2


# -- texture -------------------------------------------------------------------------------------

class FoulingPatch(Params):
    """A disc of fouling on the hull, at plane coordinates (u, v) from the hull's origin (see the module)."""

    u_m: float = Field(description="m along e_u (horizontal; east on a wall facing south or north)")
    v_m: float = Field(description="m along e_v (up the slope; -z on a wall)")
    radius_m: PositiveFloat = Field(0.15, description="m")


class HullTexture(Params):
    seam_spacing_m: NonNegativeFloat = Field(1.0, description="m between seams (lines of constant v); 0 for none")
    butt_spacing_m: NonNegativeFloat = Field(4.0, description="m between butts (lines of constant u); 0 for none")
    seam_width_m: PositiveFloat = Field(0.012, description="m")
    welds: bool = Field(True, description="a raised weld bead mid-way between butts")
    weld_width_m: PositiveFloat = Field(0.016, description="m")
    fouling_fraction: float = Field(0.1, ge=0.0, le=1.0, description="fraction of the surface fouled")
    paint_albedo: float = Field(0.6, gt=0.0, le=1.0)
    seam_albedo: float = Field(0.12, ge=0.0, le=1.0)
    fouling_albedo: float = Field(0.3, ge=0.0, le=1.0)
    fouling_patches: tuple[FoulingPatch, ...] = Field(
        (), description="discs of fouling where a mission wants them, over the random fouling; like the rest of "
                        "the texture they repeat every tile period (tile_m, rounded to the seam and butt spacings)")
    texel_m: PositiveFloat = Field(0.004, description="m per texel at full resolution")
    tile_m: PositiveFloat = Field(4.0, description="approximate texture period, m")
    seed: int = 1


SEA_FLOOR = HullTexture(seam_spacing_m=0.0, butt_spacing_m=0.0, welds=False, fouling_fraction=0.35,
                        paint_albedo=0.45, fouling_albedo=0.25, seed=2)


@dataclass(frozen=True)
class Texture:
    """A periodic albedo tile (uint8, 255 = albedo 1) and its mipmaps; ``du``, ``dv`` = m per texel at level 0."""

    levels: tuple[np.ndarray, ...]
    du: float
    dv: float


def _period(spacing: float, target: float) -> float:
    return spacing * max(1, round(target / spacing)) if spacing > 0.0 else target


def _periodic_noise(shape: tuple[int, int], scale_px: float, rng: np.random.Generator) -> np.ndarray:
    """Unit-std Gaussian noise smoothed over ``scale_px`` and periodic over the tile (FFT at low resolution)."""
    cv2 = _cv2()
    f = 1
    while f < TILE_MULTIPLE and 2 * f * 4 <= scale_px:
        f *= 2
    ny, nx = shape[0] // f, shape[1] // f
    white = rng.standard_normal((ny, nx))
    ky = np.fft.fftfreq(ny)[:, None]
    kx = np.fft.rfftfreq(nx)[None, :]
    sigma = scale_px / f
    field = np.fft.irfft2(np.fft.rfft2(white) * np.exp(-2.0 * (math.pi * sigma) ** 2 * (kx**2 + ky**2)), s=(ny, nx))
    field = (field / (field.std() or 1.0)).astype(np.float32)
    if f == 1:
        return field
    pad = 2
    big = cv2.resize(np.pad(field, pad, mode="wrap"), ((nx + 2 * pad) * f, (ny + 2 * pad) * f),
                     interpolation=cv2.INTER_LINEAR)
    return big[pad * f:pad * f + shape[0], pad * f:pad * f + shape[1]]


def _line_coverage(coord: np.ndarray, spacing: float, width: float, texel: float) -> np.ndarray:
    """1 on a line of ``width`` every ``spacing`` (lines at multiples of it), 0 elsewhere, antialiased."""
    d = np.abs(np.mod(coord + 0.5 * spacing, spacing) - 0.5 * spacing)
    return np.clip(0.5 * width / texel - d / texel + 0.5, 0.0, 1.0).astype(np.float32)


@lru_cache(maxsize=4)
def make_texture(tex: HullTexture) -> Texture:
    """The texture tile of ``tex`` (cached: the hull is the same for every frame and camera)."""
    cv2 = _cv2()
    rng = np.random.default_rng(tex.seed)
    lu, lv = _period(tex.butt_spacing_m, tex.tile_m), _period(tex.seam_spacing_m, tex.tile_m)
    nu = max(TILE_MULTIPLE, TILE_MULTIPLE * round(lu / tex.texel_m / TILE_MULTIPLE))
    nv = max(TILE_MULTIPLE, TILE_MULTIPLE * round(lv / tex.texel_m / TILE_MULTIPLE))
    du, dv = lu / nu, lv / nv
    u = ((np.arange(nu) + 0.5) * du)[None, :]  # the line patterns are 1-D: computed on a row or a column
    v = ((np.arange(nv) + 0.5) * dv)[:, None]

    albedo = np.float32(tex.paint_albedo) * (np.float32(1.0) + np.float32(MOTTLING) * _periodic_noise(
        (nv, nu), MOTTLING_SCALE_M / du, rng))
    if tex.welds and tex.butt_spacing_m > 0.0:
        # the bead at u = (k + 1/2) B: crest on its -u half, shadow on its +u half
        x = np.mod(u, tex.butt_spacing_m) - 0.5 * tex.butt_spacing_m
        half = 0.5 * tex.weld_width_m
        crest = np.clip((x + half) / du + 0.5, 0.0, 1.0) * np.clip(-x / du + 0.5, 0.0, 1.0)
        shadow = np.clip(x / du + 0.5, 0.0, 1.0) * np.clip((half - x) / du + 0.5, 0.0, 1.0)
        albedo *= (1.0 + (WELD_CREST_GAIN - 1.0) * crest + (WELD_SHADOW_GAIN - 1.0) * shadow).astype(np.float32)
    for coord, spacing, texel in ((v, tex.seam_spacing_m, dv), (u, tex.butt_spacing_m, du)):
        if spacing > 0.0:
            cover = _line_coverage(coord, spacing, tex.seam_width_m, texel)
            albedo += (np.float32(tex.seam_albedo) - albedo) * cover
    if tex.fouling_fraction > 0.0:
        blobs = _periodic_noise((nv, nu), FOULING_SCALE_M / du, rng)
        level = float(np.quantile(blobs[::4, ::4], 1.0 - tex.fouling_fraction))
        cover = np.clip((blobs - np.float32(level)) * np.float32(4.0), 0.0, 1.0)  # soft edges
        grain = rng.standard_normal((nv, nu), dtype=np.float32)
        fouled = np.float32(tex.fouling_albedo) * (np.float32(1.0) + np.float32(FOULING_GRAIN) * grain)
        albedo += (fouled - albedo) * cover
    for patch in tex.fouling_patches:  # a disc, its distance taken across the tile's period, antialiased
        du_m = np.mod(u - patch.u_m + 0.5 * lu, lu) - 0.5 * lu
        dv_m = np.mod(v - patch.v_m + 0.5 * lv, lv) - 0.5 * lv
        cover = np.clip((patch.radius_m - np.sqrt(du_m**2 + dv_m**2)) / min(du, dv) + 0.5, 0.0, 1.0).astype(np.float32)
        grain = rng.standard_normal((nv, nu), dtype=np.float32)
        fouled = np.float32(tex.fouling_albedo) * (np.float32(1.0) + np.float32(FOULING_GRAIN) * grain)
        albedo += (fouled - albedo) * cover
    level0 = np.clip(albedo * np.float32(255.0) + np.float32(0.5), 0, 255).astype(np.uint8)
    levels = [level0]
    while len(levels) < 5 and min(levels[-1].shape) >= 2 * MIN_MIP_SIDE and levels[-1].shape[0] % 2 == 0 \
            and levels[-1].shape[1] % 2 == 0:
        h, w = levels[-1].shape
        levels.append(cv2.resize(levels[-1], (w // 2, h // 2), interpolation=cv2.INTER_AREA))
    for lev in levels:
        lev.setflags(write=False)
    return Texture(tuple(levels), du, dv)


# -- geometry ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Plane:
    """A textured plane: a point ``o`` (texture origin), unit normal ``n`` towards the water, axes e_u, e_v."""

    o: np.ndarray
    n: np.ndarray
    e_u: np.ndarray
    e_v: np.ndarray
    texture: HullTexture


def _axes(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    e_u = np.cross(n, (0.0, 0.0, 1.0))
    if np.linalg.norm(e_u) < PARALLEL_EPS:  # a horizontal plane: the limit of a tilting one, east
        e_u = np.array((0.0, 1.0, 0.0)) - n[1] * n
    e_u = e_u / np.linalg.norm(e_u)
    return e_u, np.cross(n, e_u)


def scene_plane(env: Any, point: np.ndarray, hull_texture: HullTexture, floor_texture: HullTexture) -> Plane | None:
    """The plane the camera at ``point`` sees: the hull (or its tangent plane), else the sea floor, else None."""
    hull = getattr(env, "hull", None)
    if hull is not None:
        n = np.asarray(hull.normal(point), dtype=float)
        n = n / np.linalg.norm(n)
        origin = getattr(hull, "origin", None)
        if origin is not None:
            o = np.asarray(origin, dtype=float)
        else:  # the foot of the NED origin on the tangent plane
            foot = point - hull.distance(point) * n
            o = n * float(n @ foot)
        e_u, e_v = _axes(n)
        return Plane(o, n, e_u, e_v, hull_texture)
    if getattr(env, "bottom_depth", None) is not None:
        n = np.array((0.0, 0.0, -1.0))
        e_u, e_v = _axes(n)
        return Plane(np.array((0.0, 0.0, float(env.bottom_depth))), n, e_u, e_v, floor_texture)
    return None


def camera_rotation(direction_body: tuple[float, float, float]) -> np.ndarray:
    """R_bc (camera to body): columns are the camera's x (right), y (down), z (optical axis) in the body frame."""
    z = np.asarray(direction_body, dtype=float)
    z = z / np.linalg.norm(z)
    ref = np.array((0.0, 0.0, 1.0))
    if abs(float(ref @ z)) > 0.9:  # looking along body z: image up is forward
        ref = np.array((-1.0, 0.0, 0.0)) * math.copysign(1.0, float(z[2]))
    y = ref - float(ref @ z) * z
    y = y / np.linalg.norm(y)
    return np.column_stack((np.cross(y, z), y, z))


def _quaternion(r: np.ndarray) -> tuple[float, float, float, float]:
    """The unit quaternion (scalar first) of a rotation matrix (Shepperd's method)."""
    tr = float(np.trace(r))
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s)
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q_v = [0.0, 0.0, 0.0]
        q_v[i] = 0.25 * s
        q_v[j] = (r[j, i] + r[i, j]) / s
        q_v[k] = (r[k, i] + r[i, k]) / s
        q = ((r[k, j] - r[j, k]) / s, *q_v)
    return tuple(float(a) for a in q)  # type: ignore[return-value]


def encode_image(img: np.ndarray, encoding: Literal["png", "jpeg"], jpeg_quality: int = 90) -> str:
    cv2 = _cv2()
    if encoding == "png":
        ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    else:
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
    if not ok:  # pragma: no cover - OpenCV refuses only malformed input
        raise ValueError(f"OpenCV could not encode a {img.shape} image as {encoding}")
    return base64.b64encode(buf.tobytes()).decode("ascii")


# -- the per-pixel passes (float32, the same operations as numpy's in-place sequence, fused) -------------
# Every scalar comes in as float32, as numpy takes a Python float against a float32 array; exp stays numpy's.
# error_model="numpy": a float division is IEEE's, as numpy's (numba's default checks every divisor for zero
# to raise ZeroDivisionError, and that branch keeps the loop from being vectorised; the divisors here are
# positive anyway): the same values, about 5x faster.


@njit(cache=True, error_model="numpy")
def _ranges(x: np.ndarray, y: np.ndarray, norm: np.ndarray, a: np.float32, b: np.float32, d0: np.float32,
            eps: np.float32, height: np.float32, max_range: np.float32, far: np.float32, m2c: np.float32,
            r: np.ndarray, two_way: np.ndarray) -> None:
    """r = norm h / max(x a + y b + d0, eps) (FAR beyond max_range) and two_way = -2 c r, per pixel."""
    rows, cols = r.shape
    for i in range(rows):
        yb = y[i, 0] * b
        for j in range(cols):
            den = x[0, j] * a
            den = den + yb
            den = den + d0
            den = max(den, eps)
            ri = norm[i, j] * height
            ri = ri / den
            if ri > max_range:
                ri = far
            r[i, j] = ri
            two_way[i, j] = ri * m2c


@njit(cache=True, error_model="numpy")
def _lit(albedo: np.ndarray, r: np.ndarray, two_way: np.ndarray, h255: np.float32, neg_b: np.float32,
         back: np.float32, spot: np.ndarray, lamp: np.float32, light: np.ndarray) -> None:
    """light = L s [albedo (h / 255) / r^3 e + B (1 - e)] with e = exp(-2 c r), per pixel."""
    rows, cols = r.shape
    for i in range(rows):
        for j in range(cols):
            ri = r[i, j]
            e = two_way[i, j]
            k = ri * ri
            k = k * ri
            k = h255 / k
            k = k * e
            v = np.float32(albedo[i, j]) * k
            w = e * neg_b
            w = w + back
            v = v + w
            v = v * spot[i, j]
            light[i, j] = v * lamp


@njit(cache=True, error_model="numpy")
def _expose(signal: np.ndarray, gain: np.float32, shot: np.float32, floor2: np.float32, noise: np.ndarray,
            add: np.float32, out: np.ndarray) -> None:
    """DN = signal g + sqrt(k_shot signal g + read^2) n + black + 1/2, clipped to [0, 255], truncated."""
    rows, cols = signal.shape
    zero = np.float32(0.0)
    full = np.float32(255.0)
    for i in range(rows):
        for j in range(cols):
            sg = signal[i, j] * gain
            v = sg * shot
            v = v + floor2
            v = np.sqrt(v)
            v = v * noise[i, j]
            v = v + sg
            v = v + add
            v = min(max(v, zero), full)
            out[i, j] = np.uint8(v)


# -- the sensor ----------------------------------------------------------------------------------

class CameraParams(SensorParams):
    rate_hz: PositiveFloat = Field(10.0, description="Hz")
    width: PositiveInt = Field(320, le=4096, description="pixels")
    height: PositiveInt = Field(240, le=4096, description="pixels")
    hfov_deg: float = Field(70.0, gt=1.0, lt=170.0, description="horizontal field of view in water, deg")
    direction_body: tuple[float, float, float] = Field((1.0, 0.0, 0.0), description="optical axis, body frame")
    position_body_m: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="lever arm, body frame, m")
    lights: float = Field(1.0, ge=0.0, le=1.0, description="lamp level")
    dark_lights: float = Field(0.0, ge=0.0, le=1.0, description="lamp level during a dark fault (auto exposure "
                                                                 "amplifies a residual glow)")
    spot_half_angle_deg: float = Field(40.0, gt=0.0, le=90.0, description="half-power half-angle of the lamps, deg")
    turbidity_ntu: NonNegativeFloat = Field(1.0, description="NTU")
    clear_water_attenuation_per_m: NonNegativeFloat = Field(0.05, description="beam attenuation c_0, 1/m")
    attenuation_per_ntu: NonNegativeFloat = Field(0.25, description="k_NTU, 1/m per NTU")
    backscatter_per_ntu: NonNegativeFloat = Field(0.02, description="B / turbidity: veiling light at saturation "
                                                                     "(on the scale of rho) per NTU")
    exposure_gain: PositiveFloat = Field(2.0, description="g with auto_exposure off: full scale is albedo 1 head-on "
                                                          "at sqrt(g) m in clear water")
    auto_exposure: bool = Field(True, description="scale g so the centre of the image averages exposure_target_dn")
    exposure_target_dn: float = Field(110.0, gt=0.0, lt=255.0, description="DN")
    exposure_gain_range: tuple[PositiveFloat, PositiveFloat] = Field((0.1, 20.0), description="g limits")
    read_noise_dn: NonNegativeFloat = Field(2.0, description="DN (1 sigma)")
    shot_noise_dn2_per_dn: NonNegativeFloat = Field(0.1, description="shot-noise variance per DN of signal")
    black_level_dn: NonNegativeFloat = Field(3.0, description="DN")
    max_range_m: PositiveFloat = Field(30.0, description="no surface is drawn farther than this, m")
    encoding: Literal["jpeg", "png"] = "jpeg"
    jpeg_quality: int = Field(90, ge=1, le=100)
    texture: HullTexture = HullTexture()
    floor_texture: HullTexture = SEA_FLOOR

    @model_validator(mode="after")
    def _check(self) -> "CameraParams":
        if not any(self.direction_body):
            raise ValueError("direction_body must not be zero")
        if self.exposure_gain_range[0] > self.exposure_gain_range[1]:
            raise ValueError("exposure_gain_range must be (low, high)")
        return self

    @property
    def attenuation_per_m(self) -> float:
        """Beam attenuation c (1/m) from the turbidity."""
        return self.clear_water_attenuation_per_m + self.attenuation_per_ntu * self.turbidity_ntu

    @property
    def backscatter(self) -> float:
        """B: the particles scatter the lamps' light back, so it grows with the turbidity."""
        return self.backscatter_per_ntu * self.turbidity_ntu


class _Grid:
    """Per-pixel quantities that depend only on the intrinsics and the lamps."""

    def __init__(self, p: CameraParams) -> None:
        w, h = p.width, p.height
        self.fx = self.fy = 0.5 * w / math.tan(math.radians(0.5 * p.hfov_deg))
        self.cx, self.cy = 0.5 * (w - 1), 0.5 * (h - 1)
        self.k_inv = np.array(((1.0 / self.fx, 0.0, -self.cx / self.fx), (0.0, 1.0 / self.fy, -self.cy / self.fy),
                               (0.0, 0.0, 1.0)))
        self.x = ((np.arange(w, dtype=np.float32) - self.cx) / self.fx)[None, :]
        self.y = ((np.arange(h, dtype=np.float32) - self.cy) / self.fy)[:, None]
        self.norm = np.sqrt(self.x**2 + self.y**2 + 1.0).astype(np.float32)
        theta = np.arccos(1.0 / self.norm)
        self.spot = np.exp(-math.log(2.0) * (theta / math.radians(p.spot_half_angle_deg)) ** 2).astype(np.float32)
        self.noise = np.empty((h, w), np.float32)
        # per-frame work arrays, reused: a 300 kB temporary costs a fresh mapping and its page faults each time
        self.r, self.two_way, self.light = (np.empty((h, w), np.float32) for _ in range(3))
        self.r_bc = camera_rotation(p.direction_body)
        self.mount = np.asarray(p.position_body_m, dtype=float)
        self.mount_position = tuple(float(a) for a in p.position_body_m)
        self.mount_quaternion = _quaternion(self.r_bc)


class Camera(Sensor):
    name: ClassVar[str] = "camera"
    reads_internal: ClassVar[bool] = False
    Params: ClassVar[type[SensorParams]] = CameraParams
    fields: ClassVar[tuple[str, ...]] = ()  # the camera applies the numeric faults to the image itself
    fault_types: ClassVar[frozenset[str]] = frozenset(FAULT_TYPES)  # dark too: its lights fail
    #: what the diagnostic agent watches of it (agents/diagnostic/sensors.py): timeout, lighting, motion
    diagnostics: ClassVar[dict[str, dict[str, Any]]] = {"camera": {
        "sample": CameraFrame, "policy": {}, "produces": ["hull_edges"], "role": "camera"}}

    def __init__(self, params: CameraParams | None = None, name: str | None = None) -> None:
        super().__init__(params, name)
        self._active: dict[int, ActiveFault] = {}
        self._grid_for: CameraParams | None = None
        self._grid: _Grid | None = None
        self._seq = 0
        self._plane_for: tuple[Any, Plane | None] | None = None  # (plate hull, its plane): one plane everywhere

    def on_fault(self, fault: ActiveFault, active: bool) -> None:
        if active:
            self._active[id(fault)] = fault
        else:
            self._active.pop(id(fault), None)

    def grid(self) -> _Grid:
        p: CameraParams = self.params  # type: ignore[assignment]
        if self._grid is None or self._grid_for is not p:  # overrides replace the params
            self._grid, self._grid_for = _Grid(p), p
        return self._grid

    def pose(self, state: Any) -> tuple[np.ndarray, np.ndarray]:
        """Camera centre (NED, m) and R_nc (camera to NED) at ``state``."""
        g = self.grid()
        return state.position + state.R @ g.mount, state.R @ g.r_bc

    def plane(self, env: Any, centre: np.ndarray) -> Plane | None:
        """:func:`scene_plane`, kept while the hull is the same flat plate."""
        p: CameraParams = self.params  # type: ignore[assignment]
        hull = getattr(env, "hull", None)
        cached = self._plane_for
        if cached is not None and cached[0] is hull and hull is not None:
            return cached[1]
        plane = scene_plane(env, centre, p.texture, p.floor_texture)
        self._plane_for = (hull, plane) if type(hull) is PlateHull else None
        return plane

    def _fault_effects(self, t: float) -> tuple[float, float, float | None]:
        """(offset DN, extra noise variance DN^2, lamp level or None) from the active faults."""
        offset, noise2, lamps = 0.0, 0.0, None
        for f in self._active.values():
            if f.type == "dark":
                lamps = self.params.dark_lights  # type: ignore[attr-defined]
            elif f.type == "noise_burst":
                noise2 += f.magnitude**2
            else:
                amount = f.offset(t)  # a bias, drift or spike (the base marks a spike fired after this sample)
                if amount is not None:
                    offset += amount
        return offset, noise2, lamps

    def render(self, state: Any, env: Any) -> np.ndarray:
        """The (height, width) uint8 image at ``state``, faults included."""
        cv2 = _cv2()
        p: CameraParams = self.params  # type: ignore[assignment]
        g = self.grid()
        offset, extra_noise2, lamps = self._fault_effects(state.t)
        lamp = p.lights if lamps is None else lamps
        centre, r_nc = self.pose(state)
        plane = self.plane(env, centre)
        c = p.attenuation_per_m

        height = float(plane.n @ (centre - plane.o)) if plane is not None else -1.0
        if float(lamp) == 0.0:  # lamps off: every lit term is zero
            light = g.light
            light.fill(0.0)
        elif height > 0.0:
            tex = make_texture(plane.texture)
            # (Python floats keep the float32 arrays float32)
            a, b, d0 = (float(k) for k in -(r_nc.T @ plane.n))  # -n . R_nc (x, y, 1) = a x + b y + d0
            f32 = np.float32
            r, two_way = g.r, g.two_way
            _ranges(g.x, g.y, g.norm, f32(a), f32(b), f32(d0), f32(PARALLEL_EPS), f32(height), f32(p.max_range_m),
                    f32(FAR_M), f32(-2.0 * c), r, two_way)
            np.exp(two_way, out=two_way)
            # mipmap level: the nearest pixel's footprint on the surface, r / (f cos i) = r^2 / (f h), is
            # resolved (farther pixels alias a little, but they are the dim ones)
            r_min = float(r.min())
            footprint = r_min * r_min / (g.fx * height)
            level = min(len(tex.levels) - 1, max(0, math.floor(math.log2(max(footprint / min(tex.du, tex.dv), 1.0)))))
            dc = d0  # the centre pixel's ray is the optical axis
            tile = tex.levels[level]
            du, dv = tex.du * 2**level, tex.dv * 2**level
            rel = centre - plane.o
            am = np.vstack((plane.e_u - float(plane.e_u @ rel) * plane.n / height,
                            plane.e_v - float(plane.e_v @ rel) * plane.n / height,
                            -plane.n / height))
            h_plane = am @ r_nc @ g.k_inv
            # keep the tile coordinates of the view near the tile (the map is int16 inside OpenCV)
            ref = h_plane @ np.array((g.cx, g.cy, 1.0)) if dc > PARALLEL_EPS else None
            u_ref = ref[0] / ref[2] if ref is not None else float(plane.e_u @ rel)
            v_ref = ref[1] / ref[2] if ref is not None else float(plane.e_v @ rel)
            rows, cols = tile.shape
            off_c = math.floor(u_ref / du / cols) * cols
            off_r = math.floor(v_ref / dv / rows) * rows
            s = np.array(((1.0 / du, 0.0, -0.5 - off_c), (0.0, 1.0 / dv, -0.5 - off_r), (0.0, 0.0, 1.0)))
            albedo = cv2.warpPerspective(tile, s @ h_plane, (p.width, p.height),
                                         flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_WRAP)
            # rho cos i / r^2 with cos i = h / r; albedo is 255 * rho
            # light = L s(theta) [rho h / r^3 exp(-2cr) + B (1 - exp(-2cr))], in place
            light = g.light
            _lit(albedo, r, two_way, f32(height / 255.0), f32(-p.backscatter), f32(p.backscatter), g.spot,
                 f32(float(lamp)), light)
        else:  # open water: only the lamps' veiling light
            light = g.spot * float(lamp * p.backscatter)
        gain = 255.0 * self._gain(light)
        # sensor noise: one seeded draw per frame (cv2.randn is ~5x faster than numpy for this)
        cv2.setRNGSeed(int(self.rng.integers(2**31 - 1)))
        cv2.randn(g.noise, 0.0, 1.0)
        img = np.empty((p.height, p.width), np.uint8)
        _expose(light, np.float32(gain), np.float32(p.shot_noise_dn2_per_dn),
                np.float32(p.read_noise_dn**2 + extra_noise2), g.noise, np.float32(p.black_level_dn + offset + 0.5),
                img)
        return img

    def _gain(self, light: np.ndarray) -> float:
        """Exposure gain g: fixed, or chosen so the central half of a lit image averages the target."""
        p: CameraParams = self.params  # type: ignore[assignment]
        if not p.auto_exposure:
            return p.exposure_gain
        h, w = light.shape
        mean = float(light[h // 4:3 * h // 4, w // 4:3 * w // 4].mean()) * 255.0
        low, high = p.exposure_gain_range
        return high if mean <= 0.0 else min(high, max(low, p.exposure_target_dn / mean))

    def measure(self, state: Any, env: Any) -> CameraFrame:
        p: CameraParams = self.params  # type: ignore[assignment]
        img = self.render(state, env)
        g = self.grid()
        self._seq += 1
        fields = dict(t=state.t, width=p.width, height=p.height, encoding=p.encoding, fx=g.fx, fy=g.fy, cx=g.cx,
                      cy=g.cy, mount_position=g.mount_position, mount_quaternion=g.mount_quaternion,
                      lights_level=p.lights, seq=self._seq)
        if p.encoding == "png":  # lossless: encoded only on its way out of the process (CameraFrame.with_pixels)
            return CameraFrame.with_pixels(img, **fields)
        return CameraFrame(data=encode_image(img, p.encoding, p.jpeg_quality), **fields)  # type: ignore[arg-type]
