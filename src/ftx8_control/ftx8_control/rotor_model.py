"""The controllers' rotor model (Section 2, eq. 4): which effectiveness matrix the observer, the
position MRAC's regressor and the allocation believe in.

Section 2 models the coaxial pairs approximately "by assigning the lower rotors ... an
effectiveness factor of 0.8"; the paper's Lambda is written for effectiveness 1 and zero rotor
heights. The controllers here use ``Lambda_c = Lambda diag(e)`` (``ftx8_control.vehicle.model_lambda``)
with ``e`` from ``vehicle.yaml`` (``/**: rotor_model: effectiveness``, read by the controllers
only; the plant uses ``vehicle.lower_effectiveness`` and the heights): by default the known 0.8 on
the lower rotors 5-8, so the commanded force is the delivered force; eight ones give the paper's
nominal Lambda (the comparison variant). The rotor heights h_t, h_b (force-to-moment coupling)
stay unmodelled in every variant: the model error the MRAC and the attitude loop must absorb.

Numpy (and :func:`lambda_w2`, compiled); no rclpy.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ftx8_interfaces_py.config import param
from .jit import njit
from .vehicle import VehicleParams, model_lambda

__all__ = ["RotorModelParams", "controller_lambda", "lambda_w2"]


@dataclasses.dataclass(frozen=True)
class RotorModelParams:
    """Per-rotor thrust/drag-torque effectiveness the controllers assume (Section 2)."""

    effectiveness: tuple[float, ...] = param(
        "-", "thrust and drag-torque factor of rotors 1-8 in the controllers' Lambda diag(e) "
             "(Sec. 2: lower rotors 5-8 at 0.8; all 1 = the paper's nominal Lambda)",
        gt=0.0, le=1.0, length=8)


def controller_lambda(vehicle: VehicleParams, params: RotorModelParams) -> np.ndarray:
    """Lambda_c = Lambda diag(e) (6, 8), the one matrix every controller block uses: w_b = Lambda_c f_r."""
    return model_lambda(vehicle, params.effectiveness)


@njit
def lambda_w2(L, w):
    """``L (w^2)``: the wrench (or its rows) of rotor speeds w (8) through a rotor model ``L`` (r, 8)
    scaled by k_f (eq. 4 as the controllers write it); summed over the rotors in order."""
    out = np.zeros(L.shape[0])
    for r in range(L.shape[0]):
        acc = 0.0
        for i in range(L.shape[1]):
            acc += L[r, i] * (w[i] * w[i])
        out[r] = acc
    return out
