"""The sensor samples a plant publishes on ``sensor/<name>``.

Every sample is a frozen :class:`eaauvs._messages.Message` with ``t`` first
(seconds on the mission clock). Units are SI (m, m/s, rad, rad/s, Pa, V, A)
unless a name says otherwise; vectors are body-frame (x forward, y starboard,
z down) unless a name says NED. A quantity the sensor could not measure is
``None``, never NaN: non-finite floats are refused (``allow_inf_nan=False``,
inherited from ``Message``).

A simulated sensor builds its samples with the ``make_*`` functions below
(``make_imu_sample`` and the like): when every value is of the plain type its
field declares (a finite float, a tuple of three of them, a bool, an int, None
where the field allows it) and within the field's bounds, the sample is built
without pydantic's validation pass, as :func:`eaauvs._messages.make_representation`
does, and holds exactly what pydantic would have kept; anything else (a NaN,
an infinity, a numpy float, an int for a float, a negative range) goes through
the model's constructor, which converts it or raises its usual
``ValidationError``. ``tests/test_sensor_fast_paths.py`` holds both paths to
the same results. A fast-built sample's ``model_fields_set`` is every field,
as if each had been given.
"""

from __future__ import annotations

import base64
from typing import TYPE_CHECKING, Any, ClassVar, Literal

from pydantic import Field, NonNegativeInt, PositiveFloat, PositiveInt, PrivateAttr, field_serializer, model_validator

from ._messages import Message, _checked, _finite3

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


_IMU_FIELDS = frozenset(("t", "attitude", "angular_rate", "specific_force"))


def make_imu_sample(t: float, attitude: Vec3, angular_rate: Vec3, specific_force: Vec3) -> ImuSample:
    """``ImuSample(...)``; finite floats and 3-tuples of them built without pydantic's pass (see the module)."""
    if (type(t) is float and t - t == 0.0 and attitude is not None and _finite3(attitude)
            and angular_rate is not None and _finite3(angular_rate)
            and specific_force is not None and _finite3(specific_force)):
        return _checked(ImuSample, {"t": t, "attitude": attitude, "angular_rate": angular_rate,
                                    "specific_force": specific_force}, _IMU_FIELDS)
    return ImuSample(t=t, attitude=attitude, angular_rate=angular_rate, specific_force=specific_force)


class PressureSample(Message):
    """Absolute pressure (Pa) of a depth sensor: atmosphere plus the water column."""

    t: float
    pressure: float


_PRESSURE_FIELDS = frozenset(("t", "pressure"))


def make_pressure_sample(t: float, pressure: float) -> PressureSample:
    """``PressureSample(...)``; finite floats built without pydantic's pass (see the module)."""
    if type(t) is float and t - t == 0.0 and type(pressure) is float and pressure - pressure == 0.0:
        return _checked(PressureSample, {"t": t, "pressure": pressure}, _PRESSURE_FIELDS)
    return PressureSample(t=t, pressure=pressure)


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


_DVL_FIELDS = frozenset(("t", "bottom_lock", "velocity", "altitude"))


def make_dvl_sample(t: float, bottom_lock: bool, velocity: Vec3 | None = None,
                    altitude: float | None = None) -> DvlSample:
    """``DvlSample(...)``; finite floats, a 3-tuple of them or None, and a velocity exactly with bottom lock
    (what ``_lock_consistent`` requires) built without pydantic's pass (see the module)."""
    if (type(t) is float and t - t == 0.0 and type(bottom_lock) is bool and _finite3(velocity)
            and bottom_lock == (velocity is not None)
            and (altitude is None or (type(altitude) is float and altitude - altitude == 0.0))):
        return _checked(DvlSample, {"t": t, "bottom_lock": bottom_lock, "velocity": velocity, "altitude": altitude},
                        _DVL_FIELDS)
    return DvlSample(t=t, bottom_lock=bottom_lock, velocity=velocity, altitude=altitude)


class SonarSample(Message):
    """An echo sounder or altimeter: ``range`` (m) along its beam, ``None`` when there is no echo."""

    t: float
    range: float | None = Field(None, ge=0.0)


_SONAR_FIELDS = frozenset(("t", "range"))


def make_sonar_sample(t: float, range: float | None = None) -> SonarSample:  # noqa: A002 - the field's name
    """``SonarSample(...)``; a finite float t and a finite range >= 0 m or None built without pydantic's pass
    (see the module)."""
    if type(t) is float and t - t == 0.0 and (range is None or (type(range) is float and range - range == 0.0
                                                                and range >= 0.0)):
        return _checked(SonarSample, {"t": t, "range": range}, _SONAR_FIELDS)
    return SonarSample(t=t, range=range)


class EncoderSample(Message):
    """Wheel encoders: accumulated ticks (``counts_per_rev`` per turn) and wheel speeds (rad/s)."""

    t: float
    left_ticks: int
    right_ticks: int
    left_speed: float
    right_speed: float
    counts_per_rev: PositiveInt


_ENCODER_FIELDS = frozenset(("t", "left_ticks", "right_ticks", "left_speed", "right_speed", "counts_per_rev"))


def make_encoder_sample(t: float, left_ticks: int, right_ticks: int, left_speed: float, right_speed: float,
                        counts_per_rev: int) -> EncoderSample:
    """``EncoderSample(...)``; finite floats, ints (not bools) and a positive ``counts_per_rev`` built without
    pydantic's pass (see the module)."""
    if (type(t) is float and t - t == 0.0 and type(left_ticks) is int and type(right_ticks) is int
            and type(left_speed) is float and left_speed - left_speed == 0.0
            and type(right_speed) is float and right_speed - right_speed == 0.0
            and type(counts_per_rev) is int and counts_per_rev > 0):
        return _checked(EncoderSample, {"t": t, "left_ticks": left_ticks, "right_ticks": right_ticks,
                                        "left_speed": left_speed, "right_speed": right_speed,
                                        "counts_per_rev": counts_per_rev}, _ENCODER_FIELDS)
    return EncoderSample(t=t, left_ticks=left_ticks, right_ticks=right_ticks, left_speed=left_speed,
                         right_speed=right_speed, counts_per_rev=counts_per_rev)


class BatterySample(Message):
    """A battery monitor: terminal voltage (V), current drawn (A), state of charge (fraction, 0-1)."""

    t: float
    voltage: float
    current: float
    soc: float = Field(ge=0.0, le=1.0)


_BATTERY_FIELDS = frozenset(("t", "voltage", "current", "soc"))


def make_battery_sample(t: float, voltage: float, current: float, soc: float) -> BatterySample:
    """``BatterySample(...)``; finite floats and a state of charge in [0, 1] built without pydantic's pass
    (see the module)."""
    if (type(t) is float and t - t == 0.0 and type(voltage) is float and voltage - voltage == 0.0
            and type(current) is float and current - current == 0.0 and type(soc) is float and 0.0 <= soc <= 1.0):
        return _checked(BatterySample, {"t": t, "voltage": voltage, "current": current, "soc": soc}, _BATTERY_FIELDS)
    return BatterySample(t=t, voltage=voltage, current=current, soc=soc)


class LeakSample(Message):
    """A leak detector: the moisture probe's output (V) and its verdict against the threshold."""

    t: float
    detected: bool
    probe_voltage: float


_LEAK_FIELDS = frozenset(("t", "detected", "probe_voltage"))


def make_leak_sample(t: float, detected: bool, probe_voltage: float) -> LeakSample:
    """``LeakSample(...)``; finite floats and a bool built without pydantic's pass (see the module)."""
    if (type(t) is float and t - t == 0.0 and type(detected) is bool and type(probe_voltage) is float
            and probe_voltage - probe_voltage == 0.0):
        return _checked(LeakSample, {"t": t, "detected": detected, "probe_voltage": probe_voltage}, _LEAK_FIELDS)
    return LeakSample(t=t, detected=detected, probe_voltage=probe_voltage)


class InternalPressureSample(Message):
    """Absolute pressure inside the dry housing (Pa); it rises as water comes in."""

    t: float
    pressure: float


_INTERNAL_PRESSURE_FIELDS = frozenset(("t", "pressure"))


def make_internal_pressure_sample(t: float, pressure: float) -> InternalPressureSample:
    """``InternalPressureSample(...)``; finite floats built without pydantic's pass (see the module)."""
    if type(t) is float and t - t == 0.0 and type(pressure) is float and pressure - pressure == 0.0:
        return _checked(InternalPressureSample, {"t": t, "pressure": pressure}, _INTERNAL_PRESSURE_FIELDS)
    return InternalPressureSample(t=t, pressure=pressure)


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


_INS_FIELDS = frozenset(("t", "position", "velocity", "attitude", "angular_rate", "position_std"))


def make_ins_sample(t: float, position: Vec3, velocity: Vec3, attitude: Vec3, angular_rate: Vec3,
                    position_std: float) -> InsSample:
    """``InsSample(...)``; finite floats, 3-tuples of them and a ``position_std`` >= 0 built without pydantic's
    pass (see the module)."""
    if (type(t) is float and t - t == 0.0 and position is not None and _finite3(position)
            and velocity is not None and _finite3(velocity) and attitude is not None and _finite3(attitude)
            and angular_rate is not None and _finite3(angular_rate)
            and type(position_std) is float and position_std - position_std == 0.0 and position_std >= 0.0):
        return _checked(InsSample, {"t": t, "position": position, "velocity": velocity, "attitude": attitude,
                                    "angular_rate": angular_rate, "position_std": position_std}, _INS_FIELDS)
    return InsSample(t=t, position=position, velocity=velocity, attitude=attitude, angular_rate=angular_rate,
                     position_std=position_std)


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
