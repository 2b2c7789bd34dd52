"""The drag models a wind graph can use, behind one small interface, by name.

A drag model turns interval k of the :class:`~factorwind.estimation.inputs.DragInputs`
into one factor on the wind W(k) (NED, m/s) and, where it has them, on the
force bias B(j) (body FRD, N) and the drag parameters G(j).  ``force_model``
says whether its residual is a body-frame force (then the calibration
chains and the force consider parameters apply); ``online`` whether it can
run causally.  Register a new model by adding it to :data:`DRAG_MODELS`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import gtsam
import numpy as np

from factors.contact import linear_drag_contact_factor
from factors.drag_factor import drag_force_factor, linear_factor, linear_factor_with_bias, px4_drag_factor
from factorwind.estimation.inputs import DragInputs

if TYPE_CHECKING:
    from factorwind.vehicle import Vehicle


@dataclass(frozen=True)
class DragKeys:
    """The variables a drag factor acts on: the wind, and the force bias / drag parameters or None."""

    wind: int
    bias: int | None = None
    parameters: int | None = None
    contact: int | None = None  # a contact force (body FRD, N) in the residual; force models only


class DragModel(Protocol):
    name: str
    force_model: bool
    online: bool

    def factor(self, drag: DragInputs, k: int, keys: DragKeys, vehicle: Vehicle) -> gtsam.NonlinearFactor:
        """The factor of interval ``k`` of ``drag`` for ``vehicle``."""
        ...


class LinearDrag:
    """Eq. 15, f = D_l Σϖ v_r,B, plus the airframe's quadratic drag when the vehicle has it or it is estimated.

    Linear in W (a C++ factor) unless the quadratic term or the drag parameters are in play.
    """

    name, force_model, online = "linear", True, True

    def factor(self, drag: DragInputs, k: int, keys: DragKeys, vehicle: Vehicle) -> gtsam.NonlinearFactor:
        quad = vehicle.quadratic_drag_coefficient
        if np.any(quad > 0) or keys.parameters is not None:
            return drag_force_factor(keys.wind, drag.A[k], drag.b[k], drag.R_bn[k], drag.velocity[k], quad,
                                     drag.sigma[k], bias_key=keys.bias, params_key=keys.parameters,
                                     force_obs=None if drag.force is None else drag.force[k], contact_key=keys.contact)
        if keys.contact is not None:
            return linear_drag_contact_factor(keys.wind, keys.contact, drag.A[k], drag.b[k], drag.sigma[k], keys.bias)
        if keys.bias is not None:
            return linear_factor_with_bias(keys.wind, keys.bias, drag.A[k], drag.b[k], drag.sigma[k])
        return linear_factor(keys.wind, drag.A[k], drag.b[k], drag.sigma[k])


class Px4Drag:
    """PX4 EKF2's ballistic + momentum drag on the horizontal body axes (nonlinear, specific force)."""

    name, force_model, online = "px4", False, True

    def factor(self, drag: DragInputs, k: int, keys: DragKeys, vehicle: Vehicle) -> gtsam.NonlinearFactor:
        return px4_drag_factor(keys.wind, drag.R_bn[k], drag.velocity[k], drag.accel_xy[k], vehicle.drag.px4_bcoef,
                               vehicle.drag.px4_mcoef, vehicle.air_density, drag.accel_sigma[k])


class RbfDrag:
    """The RBF inverse model (eqs. 17–20): an airspeed from the force, linear in W; offline only."""

    name, force_model, online = "rbf", False, False

    def factor(self, drag: DragInputs, k: int, keys: DragKeys, vehicle: Vehicle) -> gtsam.NonlinearFactor:
        R = drag.R_bn[k]
        assert drag.rbf_airspeed is not None and drag.rbf_sigma is not None  # prepared by build_drag for rbf
        return linear_factor(keys.wind, -R.T, drag.rbf_airspeed[k] - R.T @ drag.velocity[k], drag.rbf_sigma)


DRAG_MODELS: dict[str, DragModel] = {m.name: m for m in (LinearDrag(), Px4Drag(), RbfDrag())}
