"""The diagnostic agent's parameters: how each stream is checked (:class:`StreamPolicy`, the built-in policies),
the thresholds of the physics cross checks (:class:`PhysicsParams`), and the agent's own
(:class:`DiagnosticParams`: checks, thresholds, persistence windows; see agents/diagnostic/agent.py)."""

from __future__ import annotations

from pydantic import (Field, NonNegativeFloat, NonNegativeInt, PositiveFloat, PositiveInt, field_validator,
                      model_validator)

from eaauvs import Params

from .geometry import Vec3
from .inputs import NoiseModel
from .sensors import DECLARED, PRODUCES, SENSOR_MODELS, SENSOR_ORDER, declarations

__all__ = ["StreamPolicy", "REP_POLICIES", "SENSOR_POLICIES", "PhysicsParams", "DiagnosticParams", "merge_policy"]


class StreamPolicy(Params):
    """How one kind of stream is checked. In a mission, give only the fields to change."""

    field: str | None = Field(None, description="the value checked for stuck and spike ('attitude.2' indexes a "
                                                "tuple); none: timeout and latency only")
    angular: bool = Field(False, description="the field is an angle: innovations wrap to [-pi, pi]")
    rate_hz: PositiveFloat | None = Field(None, description="expected rate; none: learned (median interval)")
    timeout_periods: PositiveFloat = Field(5.0, description="timeout = this many periods")
    min_timeout: PositiveFloat = Field(0.25, description="s; floor of the timeout (scheduling jitter)")
    stuck_samples: NonNegativeInt = Field(8, description="unchanged samples that make a value stuck; 0: off")
    stuck_duration: float = Field(0.7, ge=0.0, description="s the value must also be unchanged")
    stuck_epsilon: float = Field(1e-9, ge=0.0, description="a change at most this large is no change")
    spike_sigma_floor: PositiveFloat | None = Field(None, description="smallest innovation sigma, field units; "
                                                    "none: no spike gate")
    spike_gate: PositiveFloat = Field(6.0, description="sigmas; a larger innovation rejects the sample")
    spike_repeat: int = Field(3, ge=2, description="rejections within spike_window that make a fault")
    spike_window: PositiveFloat = Field(2.0, description="s")
    predict_samples: int = Field(5, ge=2, le=50, description="accepted samples the prediction line is fitted to")
    reseed_after: int = Field(10, ge=2, description="consecutive rejections after which the new level is accepted")
    warmup_samples: NonNegativeInt = Field(10, description="first predicted samples accepted unjudged, teaching "
                                           "the gate the stream's innovation sigma")
    innovation_k: PositiveFloat = Field(1.5, description="CUSUM allowance on the normalised innovation (sigmas)")
    innovation_h: PositiveFloat = Field(40.0, description="CUSUM threshold (sigmas); lowers trust only")
    max_latency: PositiveFloat = Field(1.0, description="s from acquisition to arrival; later is 'delayed'")
    latency_persist: float = Field(1.0, ge=0.0, description="s of late samples before 'delayed'")
    restore_after: PositiveFloat = Field(5.0, description="s without the fault before the stream is trusted again")


# Built-in policies, per representation kind and per raw sensor. A mission gives only what it changes.
REP_POLICIES: dict[str, StreamPolicy] = {
    "depth": StreamPolicy(field="depth", spike_sigma_floor=0.01),
    "heading": StreamPolicy(field="heading", angular=True, spike_sigma_floor=0.01),
    "attitude": StreamPolicy(field="theta", spike_sigma_floor=0.01),  # psi and phi are not unique at 90 deg
    "altitude": StreamPolicy(field="altitude", spike_sigma_floor=0.2, spike_repeat=5, reseed_after=3),  # a cliff
    # is a level shift: followed after 3 samples, before the 5 rejections that would make a fault
    "velocity": StreamPolicy(field="u", spike_sigma_floor=0.02),
    "odometry": StreamPolicy(field="speed", stuck_samples=0),  # at rest an odometer legitimately repeats
    "hull_edges": StreamPolicy(field="contrast"),  # a frozen camera repeats it; brightness is rounded to 0.01 DN
    "obstacle": StreamPolicy(field="range"),  # None while clear ahead; ranges jump at edges: no spike gate
}
SENSOR_POLICIES: dict[str, StreamPolicy] = {n: StreamPolicy(**DECLARED[n].policy) for n in SENSOR_ORDER}


class PhysicsParams(Params):
    """Thresholds of the physics-aware cross checks (see agents/diagnostic/checks/residual.py)."""

    noise: NoiseModel = Field(default_factory=NoiseModel)
    clip: PositiveFloat = Field(4.0, description="sigmas at which a residual increment is clipped before its "
                                "CUSUM (one outlier moves it by at most this)")
    nis_window: int = Field(25, ge=5, description="increments over which the mean NIS is taken")
    nis_gate: PositiveFloat = Field(3.0, description="mean NIS above which a residual is too noisy to confirm a "
                                    "sensor (chi-square of 25 dof: 2.4 at p = 1e-6)")
    cross_persist: float = Field(2.0, ge=0.0, description="s a cross check's verdict must hold before it is "
                                 "raised: a sensor's own detectors (stuck, timeout: 0.5-1.6 s) speak first")
    # IMU: attitude against gyro
    imu_block_s: PositiveFloat = Field(0.5, description="s; medians of the IMU residual over blocks this long")
    imu_step_floor: PositiveFloat = Field(0.012, description="rad; the smallest attitude step that is a fault")
    imu_step_sigma: PositiveFloat = Field(6.0, description="sigmas of the difference of the medians of two 1 s "
                                          "windows 1.5 s apart")
    imu_spike_floor: PositiveFloat = Field(0.03, description="rad; a sample whose rotation from the previous one "
                                           "is off the gyro's by more (and by 6 sigmas) is a spike, rejected")
    imu_noise_factor: PositiveFloat = Field(2.5, description="an attitude whose spread within a block exceeds "
                                            "this many times its noise (plus a third of the step floor) is noisy")
    imu_allowance: PositiveFloat = Field(0.004, description="rad/s of attitude-vs-gyro rate the CUSUM ignores")
    imu_threshold: PositiveFloat = Field(0.05, description="rad of unexplained rotation that is a fault")
    imu_bias_tau: PositiveFloat = Field(30.0, description="s; time constant of the learned gyro bias")
    imu_warmup: PositiveFloat = Field(10.0, description="s over which the gyro bias is learned before judging")
    imu_max_gap: PositiveFloat = Field(0.25, description="s; a longer gap between IMU samples restarts the checks")
    # IMU against DVL
    strap_allowance: PositiveFloat = Field(0.012, description="m/s^2 of unexplained acceleration the CUSUM "
                                           "ignores (plus the speed times the gyro bias tolerance)")
    strap_threshold: PositiveFloat = Field(0.1, description="m/s of unexplained velocity change that is a fault")
    strap_step_floor: PositiveFloat = Field(0.035, description="m/s; the smallest DVL velocity step that is a fault")
    strap_step_sigma: PositiveFloat = Field(4.0, description="sigmas of the block median difference")
    strap_block: int = Field(5, ge=3, description="DVL intervals per block of the step test")
    # pressure against DVL heave
    drift_allowance: PositiveFloat = Field(0.0025, description="m/s of depth rate the DVL need not explain: half "
                                           "the slowest drift to catch (0.005 m/s)")
    drift_threshold: PositiveFloat = Field(0.1, description="m of unexplained depth change that is a fault")
    drift_min_depth: float = Field(0.5, ge=0.0, description="m; shallower, the pressure depth clamps at 0")
    dvl_max_gap: PositiveFloat = Field(1.0, description="s; DVL samples further apart restart the checks")
    pitch_ratio_tolerance: float = Field(0.5, gt=0.0, lt=1.0, description="relative tolerance of the u/g ratio "
                                         "of the vertical and strapdown-x rates that marks a pitch error")


class DiagnosticParams(Params):
    streams: dict[str, StreamPolicy] = Field(default_factory=dict, description="per representation kind, merged "
                                             "onto the built-in policies (REP_POLICIES); unknown kinds: timeout only")
    sensors: dict[str, StreamPolicy] = Field(default_factory=dict, description="per raw sensor, merged onto "
                                             "SENSOR_POLICIES")
    watch_sensors: list[str] = Field(default_factory=lambda: list(SENSOR_MODELS),
                                     description="raw sensors watched on sensor/<name> (default: every sensor "
                                     "that declares itself, agents/diagnostic/sensors.py)")
    produces: dict[str, list[str]] = Field(default_factory=lambda: {k: list(v) for k, v in PRODUCES.items()},
                                           description="sensor -> representation kinds a fault of it invalidates "
                                           "(each a kind, or kind/source for one source)")
    max_pitch_deg: float = Field(80.0, gt=0.0, lt=90.0, description="deg; beyond it the heading is not gated")
    inbox: PositiveInt = Field(20000, description="samples buffered between slow steps (drop-oldest)")
    max_streams: PositiveInt = Field(256, description="streams monitored at most")
    flap_window: PositiveFloat = Field(60.0, description="s; each raise within it doubles the clearing window")
    max_restore_after: PositiveFloat = Field(60.0, description="s; the longest clearing window")
    trust_step: PositiveFloat = Field(0.2, le=1.0, description="a trust change this large is published")
    # depth, DVL and IMU against each other
    physics: PhysicsParams = Field(default_factory=PhysicsParams, description="the cross checks of pressure, "
                                   "DVL and IMU: noise model, thresholds (agents/diagnostic/checks/residual.py)")
    # odometry yaw rate vs gyro
    yaw_window: PositiveFloat = Field(2.0, description="s")
    yaw_allowance: PositiveFloat = Field(0.05, description="rad/s")
    yaw_threshold: PositiveFloat = Field(0.5, description="rad of unexplained turn")
    # DVL
    lock_persist: NonNegativeFloat = Field(0.5, description="s without bottom lock before dvl.no_bottom_lock")
    # camera
    full_scale_dn: PositiveFloat = Field(255.0, description="full scale of the frame and of hull_edges brightness")
    dark_level: float = Field(0.08, gt=0.0, lt=1.0, description="mean level (fraction of full scale) below which "
                              "the image is dark")
    min_contrast: float = Field(0.03, gt=0.0, lt=1.0, description="raw frame: standard deviation (fraction of "
                                "full scale) below which contrast is too low")
    min_edge_contrast: PositiveFloat = Field(0.01, description="hull_edges: edge contrast (1/px) below which "
                                             "contrast is too low (camera-edges halves confidence at 0.04)")
    min_coherence: float = Field(0.3, ge=0.0, le=1.0, description="hull_edges coherence below which it is "
                                 "inconsistent")
    coherence_max_turn_rate: PositiveFloat = Field(0.3, description="rad/s; turning faster explains incoherence")
    dark_persist: NonNegativeFloat = Field(0.25, description="s of dark frames before camera.dark")
    contrast_persist: NonNegativeFloat = Field(2.0, description="s")
    coherence_persist: NonNegativeFloat = Field(1.0, description="s")
    # camera image motion against the vehicle's own motion
    camera_axis_body: Vec3 | None = Field(None, description="optical axis, body frame; none: from the frames' "
                                          "mount (sensor/camera), else body x")
    camera_surface_normal_body: Vec3 | None = Field(None, description="normal of the surface filmed, pointing "
                                                    "away from the camera, body frame (a hull crawler: [0, 0, 1]);"
                                                    " none: a surface facing the camera")
    motion_allowance: PositiveFloat = Field(0.03, description="rad/s of image rotation the CUSUM ignores")
    motion_relative: NonNegativeFloat = Field(0.3, description="... plus this fraction of the predicted rate "
                                              "(perspective, translation)")
    motion_threshold: PositiveFloat = Field(0.3, description="rad of image rotation the vehicle does not explain")
    motion_match_gate: PositiveFloat = Field(0.15, description="rad; a larger frame-to-frame change is another "
                                             "line")
    motion_match_offset_px: PositiveFloat = Field(30.0, description="px; likewise for the offset")
    motion_max_gap: PositiveFloat = Field(0.5, description="s; frames further apart are not compared")
    moving_rate: PositiveFloat = Field(0.05, description="rad/s; turning faster, the image must move")
    moving_speed: PositiveFloat = Field(0.05, description="m/s over ground; moving faster, the image must move")
    frozen_angle_rad: NonNegativeFloat = Field(1e-4, description="rad; a smaller change of the dominant line "
                                               "is no change (the detector's jitter is about 0.003 rad)")
    frozen_offset_px: NonNegativeFloat = Field(0.005, description="px; likewise for its offset (hull_edges "
                                               "rounds it to 0.01 px; the jitter is about 0.3 px)")
    motion_persist: NonNegativeFloat = Field(0.5, description="s of frozen or inconsistent image motion before "
                                             "camera.motion_inconsistent")
    # opportunities
    in_view_persist: NonNegativeFloat = Field(1.0, description="s of lit frames with lines before "
                                              "opportunity.hull_edges_in_view")
    out_of_view_s: PositiveFloat = Field(3.0, description="s of lit frames without lines before the edges count "
                                         "as out of view (and may be announced again)")
    # dangers
    leak_persist: NonNegativeFloat = Field(1.5, description="s of 'detected' before danger.leak (latched)")
    leak_corroboration_pa: PositiveFloat = Field(300.0, description="housing pressure rise that confirms a leak "
                                                 "(60 sigma of the housing sensor; 0.015 l of water in 5 l of air)")
    adhesion_margin_m: PositiveFloat = Field(0.03, description="growth of the wheel axis' height over the hull "
                                             "(from the hull range and theta_surface) over the attached height "
                                             "(learned in the first seconds) that means the wheels left the hull")
    hull_sonar_position_m: tuple[float, float, float] = Field(
        (0.2, 0.0, -0.1), description="m, body frame from the wheel axis, the hull-range sonar looking along body "
                                      "z (the Searazor's)")
    adhesion_learn_s: PositiveFloat = Field(1.0, description="s of hull range samples to learn the attached range")
    adhesion_persist: NonNegativeFloat = Field(0.2, description="s beyond the margin before danger.adhesion (latched)")
    obstacle_warning_range_m: PositiveFloat = Field(5.0, description="m; an echo closer is danger.obstacle "
                                                    "(warning)")
    obstacle_warning_ttc_s: PositiveFloat = Field(10.0, description="s; ... or a shorter time to collision")
    obstacle_critical_range_m: PositiveFloat = Field(1.5, description="m; closer, danger.obstacle is critical")
    obstacle_critical_ttc_s: PositiveFloat = Field(4.0, description="s; ... or a shorter time to collision")
    obstacle_persist: NonNegativeFloat = Field(0.5, description="s of echoes within a threshold before "
                                               "danger.obstacle (one echo from a fish is shorter)")
    obstacle_hold_s: NonNegativeFloat = Field(0.35, description="s a lost ping keeps the last echo's verdict")
    obstacle_hysteresis: float = Field(0.25, ge=0.0, le=2.0, description="a raised obstacle clears only beyond "
                                       "(1 + this) x the thresholds...")
    obstacle_clear_s: PositiveFloat = Field(2.0, description="... for this long (s)")
    low_battery_soc: float = Field(0.25, ge=0.0, le=1.0)
    critical_battery_soc: float = Field(0.1, ge=0.0, le=1.0)
    battery_persist: NonNegativeFloat = Field(5.0, description="s")
    # internal coupling
    coupling_on: NonNegativeFloat = Field(1.0, description="s of abnormal residuals before behaviour.abnormal")
    coupling_off: PositiveFloat = Field(2.0, description="s of normal residuals before behaviour.normal")
    prediction_max_wait: PositiveFloat = Field(2.0, description="s after t_for to wait for a perception")
    # resources
    load_budget: PositiveFloat = Field(0.8, description="declared load of the active processes, cores")
    overload_persist: NonNegativeFloat = Field(3.0, description="s")
    keep_kinds: list[str] = Field(default_factory=lambda: ["depth"], description="kinds never inhibited "
                                  "(the safety envelope needs depth)")
    inhibit_after: NonNegativeFloat = Field(2.0, description="s a process is unneeded before it is inhibited")

    @model_validator(mode="after")
    def _levels(self) -> "DiagnosticParams":
        if self.obstacle_critical_range_m > self.obstacle_warning_range_m or \
                self.obstacle_critical_ttc_s > self.obstacle_warning_ttc_s:
            raise ValueError("the obstacle's critical thresholds must not exceed its warning thresholds")
        for name in ("camera_axis_body", "camera_surface_normal_body"):
            v = getattr(self, name)
            if v is not None and not any(v):
                raise ValueError(f"{name} must not be zero")
        return self

    @field_validator("watch_sensors")
    @classmethod
    def _known_sensors(cls, v: list[str]) -> list[str]:
        known = declarations()  # as the sensors declare themselves, a plug-in's included
        unknown = [name for name in v if name not in known]
        if unknown:
            raise ValueError(f"unknown sensor {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        return v


def merge_policy(builtin: StreamPolicy | None, user: StreamPolicy | None) -> StreamPolicy:
    base = builtin or StreamPolicy()
    if user is None:
        return base
    return base.model_copy(update={k: getattr(user, k) for k in user.model_fields_set})
