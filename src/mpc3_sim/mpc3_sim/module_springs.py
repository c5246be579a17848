"""The laws of the module suspension (pure): pre-tensioned radial springs and their front/rear split (tilt)."""

from __future__ import annotations

from mpc3_common.config.robot import ModuleConfig


def module_spring_force(compression: float, rate: float, module: ModuleConfig) -> float:
    """N, force pushing the module out against the wall: F = F0 + k x + c x_dot (x = compression, m).

    The springs are mounted with the pre-tension F0, which the extended stop holds at x = 0; the stops at
    0 and max_compression are joint limits of the world, not part of this law.
    """
    s = module.spring
    return s.pretension + s.stiffness * compression + s.damping * rate


def tilt_spring_torque(tilt: float, rate: float, module: ModuleConfig) -> float:
    """N m, torque restoring the module's tilt: the front and rear halves of the springs (k/2 each at
    +-span/2) give tau = k span^2 / 4 * phi + c phi_dot; the pre-tension of the two halves cancels."""
    return module.tilt_stiffness * tilt + module.spring.tilt_damping * rate


def roller_yaw_torque(yaw: float, rate: float, module: ModuleConfig) -> float:
    """N m, torque centring a caster roller (yaw psi): tau = k_yaw psi + c_yaw psi_dot (0 without casters).

    The world couples the yaws of a track's rollers (psi_k proportional to the roller's offset x_k: the belt
    bends sideways into an arc), so k_yaw is the belt's lateral bending stiffness seen at one roller."""
    y = module.track.roller_yaw
    return 0.0 if y is None else y.stiffness * yaw + y.damping * rate


