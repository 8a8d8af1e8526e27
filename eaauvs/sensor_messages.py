"""The sensor samples a plant publishes on ``sensor/<name>``.

Every sample is a frozen :class:`eaauvs.messages.Message` with ``t`` first
(seconds on the mission clock). Units are SI (m, m/s, rad, rad/s, Pa, V, A)
unless a name says otherwise; vectors are body-frame (x forward, y starboard,
z down) unless a name says NED. A quantity the sensor could not measure is
``None``, never NaN: non-finite floats are refused (``allow_inf_nan=False``,
inherited from ``Message``).
"""

from __future__ import annotations

import base64
from typing import TYPE_CHECKING, Any, Literal

from pydantic import Field, NonNegativeInt, PositiveFloat, PositiveInt, PrivateAttr, field_serializer, model_validator

from .messages import Message

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

__all__ = [
    "ImuSample", "PressureSample", "DvlSample", "SonarSample", "EncoderSample", "BatterySample", "LeakSample",
    "InternalPressureSample", "CameraFrame", "SENSOR_MESSAGES",
]

Vec3 = tuple[float, float, float]


class ImuSample(Message):
    """An AHRS/IMU sample.

    ``attitude`` = (phi, theta, psi) ZYX Euler angles (rad); ``angular_rate``
    = (p, q, r) (rad/s, with the gyro bias); ``specific_force`` = what the
    accelerometer measures, f_b = a_b - R^T g_NED (m/s^2), i.e. (0, 0, -g)
    at rest and level.
    """

    t: float
    attitude: Vec3
    angular_rate: Vec3
    specific_force: Vec3


class PressureSample(Message):
    """Absolute pressure (Pa) of a depth sensor: atmosphere plus the water column."""

    t: float
    pressure: float


class DvlSample(Message):
    """Doppler velocity log: body-frame velocity over the ground (m/s) while locked on the bottom."""

    t: float
    bottom_lock: bool
    velocity: Vec3 | None = None
    altitude: float | None = None

    @model_validator(mode="after")
    def _lock_consistent(self) -> "DvlSample":
        if self.bottom_lock != (self.velocity is not None):
            raise ValueError("a DVL sample has a velocity exactly when it has bottom lock")
        return self


class SonarSample(Message):
    """An echo sounder or altimeter: ``range`` (m) along its beam, ``None`` when there is no echo."""

    t: float
    range: float | None = Field(None, ge=0.0)


class EncoderSample(Message):
    """Wheel encoders: accumulated ticks (``counts_per_rev`` per turn) and wheel speeds (rad/s)."""

    t: float
    left_ticks: int
    right_ticks: int
    left_speed: float
    right_speed: float
    counts_per_rev: PositiveInt


class BatterySample(Message):
    """A battery monitor: terminal voltage (V), current drawn (A), state of charge (fraction, 0-1)."""

    t: float
    voltage: float
    current: float
    soc: float = Field(ge=0.0, le=1.0)


class LeakSample(Message):
    """A leak detector: the moisture probe's output (V) and its verdict against the threshold."""

    t: float
    detected: bool
    probe_voltage: float


class InternalPressureSample(Message):
    """Absolute pressure inside the dry housing (Pa); it rises as water comes in."""

    t: float
    pressure: float


class CameraFrame(Message):
    """A grayscale camera image, encoded (``png`` or ``jpeg``) and base64'd in ``data``.

    Intrinsics: ``fx``, ``fy``, ``cx``, ``cy`` (pixels; pinhole, no distortion).
    Camera frame: x right, y down, z along the optical axis. The mounting is
    ``mount_position`` (body frame, m) and ``mount_quaternion`` (camera to
    body, scalar first); the vehicle's pose at ``t`` comes from navigation.
    ``lights_level`` is the commanded lamp level (0-1), not what the lamps did.

    A lossless (``png``) frame made in this process by :meth:`with_pixels`
    carries its pixels and is encoded only on its way out: its JSON (to a
    remote peer, to a recording) holds the PNG, and :meth:`decode` in this
    process returns the pixels without a round trip through the codec. Both
    give the same image, pixel for pixel, because PNG is lossless; a JPEG frame
    is always encoded at once, so that every subscriber sees the same lossy
    image. In this process ``data`` of such a frame is empty: read
    :meth:`encoded` for the base64 text.
    """

    t: float
    width: PositiveInt
    height: PositiveInt
    encoding: Literal["png", "jpeg"]
    data: str = Field(repr=False)
    fx: PositiveFloat
    fy: PositiveFloat
    cx: float
    cy: float
    mount_position: Vec3 = (0.0, 0.0, 0.0)
    mount_quaternion: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    lights_level: float = Field(1.0, ge=0.0, le=1.0)
    seq: NonNegativeInt = 0

    _pixels: Any = PrivateAttr(default=None)  # (height, width) uint8, read-only, of a frame made here

    @classmethod
    def with_pixels(cls, pixels: "np.ndarray", **fields: Any) -> "CameraFrame":
        """A ``png`` frame of these pixels, encoded only when it is serialised (see the class)."""
        if fields.get("encoding") != "png":
            raise ValueError("only a lossless (png) frame may carry its pixels; a jpeg one is encoded at once")
        frame = cls(data="", **fields)
        if pixels.shape != (frame.height, frame.width) or pixels.dtype.name != "uint8":
            raise ValueError(f"pixels of shape {pixels.shape} ({pixels.dtype}) for a {frame.width}x{frame.height} "
                             "uint8 frame")
        pixels = pixels.copy()
        pixels.setflags(write=False)
        frame._pixels = pixels
        return frame

    @field_serializer("data")
    def _data_out(self, data: str) -> str:
        return self.encoded() if not data and self._pixels is not None else data

    def encoded(self) -> str:
        """``data``, the base64 of the encoded image (a frame carrying its pixels is encoded now)."""
        if self.data or self._pixels is None:
            return self.data
        try:
            import cv2
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise ImportError("encoding camera frames needs OpenCV: pip install opencv-python-headless") from exc
        ok, buf = cv2.imencode(".png", self._pixels, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        if not ok:  # pragma: no cover - OpenCV refuses only malformed input
            raise ValueError(f"OpenCV could not encode camera frame {self.seq} as png")
        return base64.b64encode(buf.tobytes()).decode("ascii")

    def decode(self) -> "np.ndarray":
        """The image as a (height, width) uint8 array (read-only when the frame carries its pixels)."""
        if self._pixels is not None:
            return self._pixels
        try:
            import cv2
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise ImportError("decoding camera frames needs OpenCV: pip install opencv-python-headless") from exc
        import numpy as np

        buf = np.frombuffer(base64.b64decode(self.data), dtype=np.uint8)  # bad base64: binascii.Error, a ValueError
        try:
            img = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE) if buf.size else None
        except cv2.error:  # OpenCV refuses the bytes outright
            img = None
        if img is None or img.shape != (self.height, self.width):
            raise ValueError(f"camera frame {self.seq} at t={self.t:g} s does not decode to a "
                             f"{self.width}x{self.height} {self.encoding} image")
        return img


SENSOR_MESSAGES: tuple[type[Message], ...] = (
    ImuSample, PressureSample, DvlSample, SonarSample, EncoderSample, BatterySample, LeakSample,
    InternalPressureSample, CameraFrame,
)
