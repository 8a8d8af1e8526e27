"""The sensor samples a plant publishes on ``sensor/<name>``.

Every sample is a frozen :class:`eaauvs._messages.Message` with ``t`` first
(seconds on the mission clock). Units are SI (m, m/s, rad, rad/s, Pa, V, A)
unless a name says otherwise; vectors are body-frame (x forward, y starboard,
z down) unless a name says NED. A quantity the sensor could not measure is
``None``, never NaN: non-finite floats are refused (``allow_inf_nan=False``,
inherited from ``Message``).

A simulated sensor builds its samples with the ``make_*`` functions below
(``make_imu_sample`` and the like): each takes its model's fields in order and
validates them with the model's own pydantic validator (what the model's
constructor and ``model_validate`` run), so a sample is validated by pydantic
whoever builds it, and pydantic converts (an int for a float, a list for a
tuple) or refuses (a NaN, an infinity, a negative range) as it always does.
"""

from __future__ import annotations

import base64
from typing import TYPE_CHECKING, Any, ClassVar, Literal

from pydantic import Field, NonNegativeInt, PositiveFloat, PositiveInt, PrivateAttr, field_serializer, model_validator

from ._messages import Message, validate_as

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

__all__ = [
    "ImuSample", "PressureSample", "DvlSample", "SonarSample", "EncoderSample", "BatterySample", "LeakSample",
    "InternalPressureSample", "InsSample", "CameraFrame", "SENSOR_MESSAGES", "make_imu_sample",
    "make_pressure_sample", "make_dvl_sample", "make_sonar_sample", "make_encoder_sample", "make_battery_sample",
    "make_leak_sample", "make_internal_pressure_sample", "make_ins_sample",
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


_validate_imu_sample = validate_as(ImuSample)


def make_imu_sample(t: float, attitude: Vec3, angular_rate: Vec3, specific_force: Vec3) -> ImuSample:
    """``ImuSample(...)`` with its fields in order, validated by pydantic (see the module)."""
    return _validate_imu_sample({"t": t, "attitude": attitude, "angular_rate": angular_rate,
                                 "specific_force": specific_force})


class PressureSample(Message):
    """Absolute pressure (Pa) of a depth sensor: atmosphere plus the water column."""

    t: float
    pressure: float


_validate_pressure_sample = validate_as(PressureSample)


def make_pressure_sample(t: float, pressure: float) -> PressureSample:
    """``PressureSample(...)`` with its fields in order, validated by pydantic (see the module)."""
    return _validate_pressure_sample({"t": t, "pressure": pressure})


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


_validate_dvl_sample = validate_as(DvlSample)


def make_dvl_sample(t: float, bottom_lock: bool, velocity: Vec3 | None = None,
                    altitude: float | None = None) -> DvlSample:
    """``DvlSample(...)`` with its fields in order, validated by pydantic (see the module)."""
    return _validate_dvl_sample({"t": t, "bottom_lock": bottom_lock, "velocity": velocity, "altitude": altitude})


class SonarSample(Message):
    """An echo sounder or altimeter: ``range`` (m) along its beam, ``None`` when there is no echo."""

    t: float
    range: float | None = Field(None, ge=0.0)


_validate_sonar_sample = validate_as(SonarSample)


def make_sonar_sample(t: float, range: float | None = None) -> SonarSample:  # noqa: A002 - the field's name
    """``SonarSample(...)`` with its fields in order, validated by pydantic (see the module)."""
    return _validate_sonar_sample({"t": t, "range": range})


class EncoderSample(Message):
    """Wheel encoders: accumulated ticks (``counts_per_rev`` per turn) and wheel speeds (rad/s)."""

    t: float
    left_ticks: int
    right_ticks: int
    left_speed: float
    right_speed: float
    counts_per_rev: PositiveInt


_validate_encoder_sample = validate_as(EncoderSample)


def make_encoder_sample(t: float, left_ticks: int, right_ticks: int, left_speed: float, right_speed: float,
                        counts_per_rev: int) -> EncoderSample:
    """``EncoderSample(...)`` with its fields in order, validated by pydantic (see the module)."""
    return _validate_encoder_sample({"t": t, "left_ticks": left_ticks, "right_ticks": right_ticks,
                                     "left_speed": left_speed, "right_speed": right_speed,
                                     "counts_per_rev": counts_per_rev})


class BatterySample(Message):
    """A battery monitor: terminal voltage (V), current drawn (A), state of charge (fraction, 0-1)."""

    t: float
    voltage: float
    current: float
    soc: float = Field(ge=0.0, le=1.0)


_validate_battery_sample = validate_as(BatterySample)


def make_battery_sample(t: float, voltage: float, current: float, soc: float) -> BatterySample:
    """``BatterySample(...)`` with its fields in order, validated by pydantic (see the module)."""
    return _validate_battery_sample({"t": t, "voltage": voltage, "current": current, "soc": soc})


class LeakSample(Message):
    """A leak detector: the moisture probe's output (V) and its verdict against the threshold."""

    t: float
    detected: bool
    probe_voltage: float


_validate_leak_sample = validate_as(LeakSample)


def make_leak_sample(t: float, detected: bool, probe_voltage: float) -> LeakSample:
    """``LeakSample(...)`` with its fields in order, validated by pydantic (see the module)."""
    return _validate_leak_sample({"t": t, "detected": detected, "probe_voltage": probe_voltage})


class InternalPressureSample(Message):
    """Absolute pressure inside the dry housing (Pa); it rises as water comes in."""

    t: float
    pressure: float


_validate_internal_pressure_sample = validate_as(InternalPressureSample)


def make_internal_pressure_sample(t: float, pressure: float) -> InternalPressureSample:
    """``InternalPressureSample(...)`` with its fields in order, validated by pydantic (see the module)."""
    return _validate_internal_pressure_sample({"t": t, "pressure": pressure})


class InsSample(Message):
    """An inertial navigation system's solution (a DVL- and depth-aided INS, e.g. iXblue PHINS).

    ``position`` = (north, east, down) NED (m); ``velocity`` = (u, v, w) body frame, over the ground (m/s);
    ``attitude`` = (phi, theta, psi) ZYX Euler angles (rad; the sensor gives psi in [-pi, pi)); ``angular_rate``
    = (p, q, r) body rates (rad/s); ``position_std`` = the INS's own 1-sigma horizontal position uncertainty
    (m, per axis, north and east), >= 0.
    """

    t: float
    position: Vec3
    velocity: Vec3
    attitude: Vec3
    angular_rate: Vec3
    position_std: float = Field(ge=0.0)


_validate_ins_sample = validate_as(InsSample)


def make_ins_sample(t: float, position: Vec3, velocity: Vec3, attitude: Vec3, angular_rate: Vec3,
                    position_std: float) -> InsSample:
    """``InsSample(...)`` with its fields in order, validated by pydantic (see the module)."""
    return _validate_ins_sample({"t": t, "position": position, "velocity": velocity, "attitude": attitude,
                                 "angular_rate": angular_rate, "position_std": position_std})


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

    wire_size: ClassVar[str] = "camera"  # remote frames are bounded by network.limits.camera_bytes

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
    InternalPressureSample, InsSample, CameraFrame,
)
