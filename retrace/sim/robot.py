"""The simulated Jackal: eq. (2) dynamics, slip/skid layers, true pose, and wheels that do not see slip.

One :class:`SimulatedRobot` is the whole plant (docs/ssmr-model-and-sim.md §6–§8):

* the velocity loop follows the references (vx_r, ω_r) by the paper's eq. (2) with the plant's
  c1…c6 (:data:`retrace.core.ssmr.PLANT_PARAMS`); vx, ω are what the wheels turn at;
* the terrain's layers (:mod:`retrace.sim.terrain`) turn vx, ω into the true motion, integrated
  in the world frame by eq. (1) with the varying ICR offset x_ICR plus the lateral skid (§7.5);
  with every layer off this is exactly eq. (1) with x0 (RK4, the same as ``ssmr.step_rk4``);
* the wheels' travel integrates the *model* velocities (scaled by ``odom_scale`` and with
  white noise), so slip, skid, ICR variation and yaw loss all show up as odometry drift (§8).

Sign convention of x0 (eq. 1): x0 is the ICR's body-frame longitudinal coordinate, forward
positive; with x0 > 0 a CCW turn on the spot swings the reference point to the right.

Pure and deterministic: no clock (``step`` takes dt), all randomness from one seed split into
independent child streams per layer (slip, skid, ICR, odometry noise).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from retrace.core import ssmr
from retrace.core.angles import wrap_angle
from retrace.jackal.kinematics import wheel_speeds_from_twist
from retrace.jackal.wheel_model import WheelReading
from retrace.sim.terrain import SlipState, TerrainMap, TerrainParams, true_body_velocity

#: Simulation step of the simulator process (200 Hz, §6).
STEP_S = 0.005


class NormalStream:
    """Unit normals from one child generator, drawn in blocks (fast, and the same for a seed)."""

    def __init__(self, rng: np.random.Generator, width: int, block: int = 2048) -> None:
        self._rng, self._width, self._block = rng, width, block
        self._buf: list[list[float]] = []
        self._i = 0

    def next(self) -> list[float]:
        """The next ``width`` unit normals."""
        if self._i >= len(self._buf):
            self._buf = self._rng.standard_normal((self._block, self._width)).tolist()
            self._i = 0
        row = self._buf[self._i]
        self._i += 1
        return row


@dataclasses.dataclass(frozen=True)
class OdometryNoise:
    """White noise on what the encoders report, per 5 ms sample (§8 design defaults)."""

    speed_std_mps: float = 0.005
    yaw_rate_std_radps: float = 0.005


@dataclasses.dataclass(frozen=True)
class TruePose:
    """Ground truth: world pose, true body velocities (v_y left positive) and the terrain."""

    time_s: float
    x_m: float
    y_m: float
    yaw_rad: float
    vx_mps: float
    vy_mps: float
    omega_radps: float
    terrain: str


@dataclasses.dataclass(frozen=True)
class OdometryPose:
    """Pose integrated from the wheels alone, in the odometry frame (origin = start pose)."""

    x_m: float
    y_m: float
    yaw_rad: float


def _layered_derivative(
    state: tuple[float, float, float, float, float], vx_ref: float, omega_ref: float,
    params: ssmr.DynamicParams, x0_m: float, ground: TerrainParams, slip: SlipState,
) -> tuple[float, float, float, float, float]:
    """d/dt of (x, y, θ, vx, ω): eq. (2) for the velocities, eq. (1) + layers for the pose (§7.5)."""
    _, _, yaw, vx, omega = state
    vx_true, omega_true, x_icr, skid = true_body_velocity(vx, omega, ground, slip, x0_m)
    dx, dy, dyaw = ssmr.kinematics(yaw, vx_true, omega_true, x_icr)  # eq. (1) with the true velocities
    if skid:
        dx -= skid * math.sin(yaw)
        dy += skid * math.cos(yaw)
    dvx, domega = ssmr.dynamics(vx, omega, vx_ref, omega_ref, params)  # eq. (2)
    return dx, dy, dyaw, dvx, domega


def clamp_reference(vx_ref: float, omega_ref: float, limits: ssmr.Limits) -> tuple[float, float]:
    """Saturate the references at the Jackal limits; non-finite becomes 0 (NaN never reaches a motor)."""
    vx = vx_ref if math.isfinite(vx_ref) else 0.0
    om = omega_ref if math.isfinite(omega_ref) else 0.0
    return (max(-limits.max_speed_mps, min(limits.max_speed_mps, vx)),
            max(-limits.max_yaw_rate_radps, min(limits.max_yaw_rate_radps, om)))


class SimulatedRobot:
    """The plant: call :meth:`step` with the references; read truth, wheels and odometry."""

    def __init__(
        self,
        terrain_map: TerrainMap | str = "indoor",
        seed: int = 0,
        *,
        start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
        x0_m: float = ssmr.NOMINAL_X0_M,
        params: ssmr.DynamicParams = ssmr.PLANT_PARAMS,
        odom_scale: float = 1.0,
        odom_noise: OdometryNoise = OdometryNoise(),
        gyro_heading: bool = False,
        gyro_bias_radps: float = 0.0002,
        limits: ssmr.Limits = ssmr.JACKAL_LIMITS,
    ) -> None:
        self.terrain_map = TerrainMap(terrain_map) if isinstance(terrain_map, str) else terrain_map
        self.params, self.x0_m, self.limits = params, x0_m, limits
        self.odom_scale, self.odom_noise = odom_scale, odom_noise
        self.gyro_heading, self.gyro_bias_radps = gyro_heading, gyro_bias_radps
        self.start_pose = start_pose
        slip_seq, skid_seq, icr_seq, odom_seq = np.random.SeedSequence(seed).spawn(4)
        self._xi_slip = NormalStream(np.random.default_rng(slip_seq), 1)
        self._xi_skid = NormalStream(np.random.default_rng(skid_seq), 1)
        self._xi_icr = NormalStream(np.random.default_rng(icr_seq), 1)
        self._xi_odom = NormalStream(np.random.default_rng(odom_seq), 3)
        self.time_s = 0.0
        self.state = (float(start_pose[0]), float(start_pose[1]), float(start_pose[2]), 0.0, 0.0)
        self.ground = self.terrain_map.at(start_pose[0], start_pose[1])
        self.slip = SlipState(slip=self.ground.slip_mean)
        self._true_velocity = (0.0, 0.0, 0.0)
        self.left_travel_rad = self.right_travel_rad = 0.0
        self.left_speed_radps = self.right_speed_radps = 0.0
        self._odom = [0.0, 0.0, 0.0]
        self.distance_m = 0.0

    # ------------------------------------------------------------------ stepping
    def step(self, vx_ref_mps: float, omega_ref_radps: float, dt_s: float = STEP_S) -> TruePose:
        """Advance ``dt_s`` with the references held (zero-order hold); returns the new truth."""
        vx_ref, omega_ref = clamp_reference(vx_ref_mps, omega_ref_radps, self.limits)
        x, y = self.state[0], self.state[1]
        self.ground = self.terrain_map.at(x, y)
        xi = (self._xi_slip.next()[0], self._xi_skid.next()[0], self._xi_icr.next()[0])
        self.slip.advance(self.ground, dt_s, xi)
        s0 = self.state
        ground, slip, params, x0 = self.ground, self.slip, self.params, self.x0_m
        h = dt_s / 2
        # classical RK4 of (x, y, θ, vx, ω), written out (this is the simulator's hot loop)
        k1 = _layered_derivative(s0, vx_ref, omega_ref, params, x0, ground, slip)
        k2 = _layered_derivative((s0[0] + h * k1[0], s0[1] + h * k1[1], s0[2] + h * k1[2], s0[3] + h * k1[3],
                                  s0[4] + h * k1[4]), vx_ref, omega_ref, params, x0, ground, slip)
        k3 = _layered_derivative((s0[0] + h * k2[0], s0[1] + h * k2[1], s0[2] + h * k2[2], s0[3] + h * k2[3],
                                  s0[4] + h * k2[4]), vx_ref, omega_ref, params, x0, ground, slip)
        k4 = _layered_derivative((s0[0] + dt_s * k3[0], s0[1] + dt_s * k3[1], s0[2] + dt_s * k3[2],
                                  s0[3] + dt_s * k3[3], s0[4] + dt_s * k3[4]),
                                 vx_ref, omega_ref, params, x0, ground, slip)
        w = dt_s / 6
        s1 = tuple(s0[i] + w * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(5))
        self.state = s1  # type: ignore[assignment]
        self.distance_m += math.hypot(s1[0] - s0[0], s1[1] - s0[1])
        vx_true, omega_true, x_icr, skid = true_body_velocity(s1[3], s1[4], self.ground, self.slip, self.x0_m)
        self._true_velocity = (vx_true, -x_icr * omega_true + skid, omega_true)
        self._advance_sensors(s0, s1, dt_s)
        self.time_s += dt_s
        return self.ground_truth()

    def _advance_sensors(self, s0: tuple[float, ...], s1: tuple[float, ...], dt_s: float) -> None:
        """Wheel travel from the model velocities (trapezoid), plus noise and scale (§8)."""
        n = self._xi_odom.next()
        noise = self.odom_noise
        vx = self.odom_scale * (0.5 * (s0[3] + s1[3]) + noise.speed_std_mps * n[0])
        omega = self.odom_scale * (0.5 * (s0[4] + s1[4]) + noise.yaw_rate_std_radps * n[1])
        left, right = wheel_speeds_from_twist(vx, omega)
        self.left_travel_rad += left * dt_s
        self.right_travel_rad += right * dt_s
        self.left_speed_radps, self.right_speed_radps = left, right
        # the odometry an encoder-only driver integrates (midpoint heading), or gyro heading
        yaw_rate = (self._true_velocity[2] + self.gyro_bias_radps + noise.yaw_rate_std_radps * n[2]
                    if self.gyro_heading else omega)
        ox, oy, oyaw = self._odom
        mid = oyaw + 0.5 * yaw_rate * dt_s
        self._odom = [ox + vx * dt_s * math.cos(mid), oy + vx * dt_s * math.sin(mid), oyaw + yaw_rate * dt_s]

    # ------------------------------------------------------------------ readings
    def ground_truth(self) -> TruePose:
        """The true pose and body velocities now."""
        x, y, yaw, _, _ = self.state
        vx, vy, om = self._true_velocity
        return TruePose(self.time_s, x, y, wrap_angle(yaw), vx, vy, om, self.ground.name)

    @property
    def model_velocity(self) -> tuple[float, float]:
        """(vx, ω) of eq. (2): what the wheels turn at."""
        return self.state[3], self.state[4]

    def wheel_reading(self) -> WheelReading:
        """The encoders: cumulative wheel angles and speeds (rad, rad/s), blind to slip."""
        return WheelReading(self.left_travel_rad, self.right_travel_rad,
                            self.left_speed_radps, self.right_speed_radps)

    def odometry(self) -> OdometryPose:
        """The wheel (or wheel + gyro) odometry pose in the odometry frame."""
        return OdometryPose(self._odom[0], self._odom[1], wrap_angle(self._odom[2]))

    def odometry_in_world(self) -> OdometryPose:
        """The odometry pose mapped into the world frame through the start pose."""
        x0, y0, yaw0 = self.start_pose
        ox, oy, oyaw = self._odom
        c, s = math.cos(yaw0), math.sin(yaw0)
        return OdometryPose(x0 + c * ox - s * oy, y0 + s * ox + c * oy, wrap_angle(yaw0 + oyaw))

    def drift_m(self) -> float:
        """Distance between the odometry pose (in the world) and the true pose."""
        o = self.odometry_in_world()
        return math.hypot(o.x_m - self.state[0], o.y_m - self.state[1])

