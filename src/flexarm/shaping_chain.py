"""Input shapers for the closed loop of an arm of N links with a servo per joint.

The N-link counterpart of :func:`flexarm.shaping.scheduled_shaper`: the shaper designed on
the natural frequency |s| / 2 pi and damping ratio of chosen oscillatory poles of
:func:`flexarm.chain_statespace.servo_chain_model` (poles damped more than
:data:`flexarm.shaping.HINGE_DAMPING` not counted as vibration modes, as for two links).
"""

from __future__ import annotations

from collections.abc import Sequence

from flexarm.chain_parameters import ChainParameters
from flexarm.chain_statespace import servo_chain_model
from flexarm.shaping import Shaper, shaper_from_poles

__all__ = ["chain_scheduled_shaper"]


def chain_scheduled_shaper(params: ChainParameters, joint_angles: Sequence[float],
                           kp: Sequence[float], modes: Sequence[int] = (1, 2, 3),
                           kind: str = "zvd", *, n_modes: int = 8,
                           damping_ratio: float = 0.0,
                           vibration_tolerance: float = 0.05) -> Shaper:
    """The shaper for the N-link closed loop's own modes at ``joint_angles``.

    Parameters
    ----------
    params : ChainParameters
    joint_angles : sequence of N - 1 floats
        theta2 ... thetaN [rad].
    kp : sequence of N floats
        Every servo's gain K_P [V/rad].
    modes : sequence of int
        Vibration modes to shape, 1 = the lowest oscillatory pole damped less than
        :data:`flexarm.shaping.HINGE_DAMPING`.
    kind : str
        One of :data:`flexarm.shaping.KINDS`.
    n_modes : int
        Free modes of the closed-loop model (the N rigid-body ones included).
    damping_ratio : float
        Structural damping of the flexible modes [-].
    vibration_tolerance : float
        V_tol of an EI shaper [-].

    Returns
    -------
    Shaper

    Examples
    --------
    >>> from flexarm.chain_parameters import load_chain_parameters
    >>> shaper = chain_scheduled_shaper(load_chain_parameters(), [1.5707963267948966],
    ...                                 [8.7, 43.9], modes=(1,), n_modes=6)
    >>> shaper.n_impulses
    3
    """
    from flexarm.statespace import closed_loop_poles

    model = servo_chain_model(params, joint_angles, kp, n_modes=n_modes,
                              damping_ratio=damping_ratio)
    return shaper_from_poles(closed_loop_poles(model.to_statespace()), modes, kind,
                             vibration_tolerance=vibration_tolerance)
