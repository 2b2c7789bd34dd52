"""The true aerodynamic force on the airframe: eq. (15) plus a quadratic part.

    f_e = D_l v_r,B Σϖ − ½ ρ C_D S ⊙ v_r,B ‖v_r,B‖          (body FRD, N)

``D_l`` (3, 3) N/(m/s · rad/s) is the vehicle file's ``[drag].linear``
(:func:`factors.drag.linear_drag_force`), v_r,B = Rᵀ(ṙ − v_w) the airspeed in
the body frame (m/s), Σϖ the sum of rotor speeds (rad/s), and ``C_D S`` the
per-axis drag areas (m²) of :attr:`Mismatch.drag_area`: the bluff-body drag
that makes the true force not exactly linear.  :attr:`Mismatch.linear_drag_scale`
multiplies ``D_l`` (1 by default; 0 leaves the rotors' H-force as the only
linear drag).  The external torque is zero:
the force acts at the centre of gravity (the paper neglects m_e, Sec. III).
"""

from __future__ import annotations

import numpy as np

from factors.drag import linear_drag_force


class BodyDrag:
    """Airframe drag of one vehicle with the quadratic mismatch ``drag_area`` (3,) m² and a factor on D_l."""

    def __init__(self, vehicle, drag_area=(0.0, 0.0, 0.0), linear_scale=1.0):
        self.linear = np.asarray(vehicle.drag.linear, dtype=float)
        if linear_scale != 1.0:
            self.linear = self.linear * float(linear_scale)
        self.quadratic = 0.5 * vehicle.air_density * np.asarray(drag_area, dtype=float)  # N/(m/s)²

    def force(self, airspeed_body, omega_sum):
        """f_e (..., 3) N for airspeeds (..., 3) body m/s and rotor-speed sums (...) rad/s."""
        v = np.asarray(airspeed_body, dtype=float)
        speed = np.sqrt((v * v).sum(axis=-1, keepdims=True))
        return linear_drag_force(self.linear, v, omega_sum) - self.quadratic * v * speed
