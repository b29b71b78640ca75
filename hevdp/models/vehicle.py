"""Longitudinal vehicle dynamics, tyre and gearbox (thesis eq. 2.1-2.5, Tables 5.1 and 5.2).

Discretisation: stage k spans [t_k, t_k+1]. Speed is taken as the mean of the two samples and
acceleration as their forward difference, so that the kinetic energy change over the stage is
exact: m * a * v_mean * dt = m/2 (v_k+1^2 - v_k^2). Rotating inertia is not part of the thesis
model; ``rotating_mass_factor`` (default 1.0) lets a user include it as an equivalent mass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRAVITY_M_S2 = 9.81


@dataclass(frozen=True)
class Body:
    """Bus body (Table 5.1) with the mass scaling of section 5.1.1 / 6.2.1."""

    mass_kg: float                       # total mass in the reference configuration (Table 5.1)
    drag_coefficient: float              # c_w (Table 5.1)
    frontal_area_m2: float               # A (Table 5.1)
    rolling_resistance: float            # f_r (Table 5.2)
    air_density_kg_m3: float             # rho: assumption (docs/models.md)
    rotating_mass_factor: float          # equivalent-mass factor for rotating inertia (assumption)
    max_speed_kmh: float                 # v_max (Table 5.1)


@dataclass(frozen=True)
class Drivetrain:
    """Single-ratio gearbox and kinematic tyre (Table 5.2, eq. 5.1)."""

    gear_ratio: float                    # i_g
    gear_efficiency: float               # eta_g, same in both directions
    wheel_radius_m: float                # r


@dataclass(frozen=True)
class StageKinematics:
    """Per-stage kinematics of a cycle (N = samples - 1 stages)."""

    speed_mps: np.ndarray      # mean speed over the stage
    accel_mps2: np.ndarray     # forward difference
    grade_rad: np.ndarray      # road angle, mean of the two samples
    dt_s: float


def stage_kinematics(speed_mps: np.ndarray, grade_percent: np.ndarray, dt_s: float) -> StageKinematics:
    """Mean speed, forward-difference acceleration and mean grade of each stage."""
    v = np.asarray(speed_mps, dtype=float)
    g = np.arctan(np.asarray(grade_percent, dtype=float) / 100.0)
    return StageKinematics(0.5 * (v[1:] + v[:-1]), np.diff(v) / dt_s, 0.5 * (g[1:] + g[:-1]), dt_s)


def wheel_force_N(kin: StageKinematics, body: Body, mass_kg: float) -> np.ndarray:
    """Traction force at the wheels, eq. 2.1-2.4 (positive propels)."""
    inertia = body.rotating_mass_factor * mass_kg * kin.accel_mps2
    grade = mass_kg * GRAVITY_M_S2 * np.sin(kin.grade_rad)
    rolling = np.where(kin.speed_mps > 0, body.rolling_resistance * mass_kg * GRAVITY_M_S2 * np.cos(kin.grade_rad), 0.0)
    aero = 0.5 * body.air_density_kg_m3 * body.drag_coefficient * body.frontal_area_m2 * kin.speed_mps**2
    return inertia + grade + rolling + aero


def wheel_power_W(kin: StageKinematics, body: Body, mass_kg: float) -> np.ndarray:
    """Power at the wheels P_W, eq. 2.5."""
    return wheel_force_N(kin, body, mass_kg) * kin.speed_mps


def motor_speed_rpm(speed_mps: np.ndarray, drive: Drivetrain, gear_ratio: float | None = None) -> np.ndarray:
    """Motor shaft speed for a vehicle speed, eq. 5.1 inverted."""
    ig = drive.gear_ratio if gear_ratio is None else gear_ratio
    return np.asarray(speed_mps) / drive.wheel_radius_m * ig * 30.0 / np.pi
