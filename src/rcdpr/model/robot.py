"""Constant design parameters of the robot (Step I, paper §3.1, §4.1.1): cables, anchors, winches."""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Optional

import numpy as np
from pydantic import BeforeValidator, Field, model_validator

from rcdpr.admission import cable_count_error
from rcdpr.errors import ProblemError
from rcdpr.parsing import NOT_BOOL
from rcdpr.model.fields import (MAX_DIAMETER, MAX_FORCE, MAX_GEARBOX_RATIO, MAX_STIFFNESS,
                                MAX_TORQUE, MAX_YOUNG_MODULUS, check_bound)
from rcdpr.model.fields import PositiveFloat, ScalarOrList, Vec3, _readonly, _set, _Strict, _to_list


class Motor(_Strict):
    """Motorization of the winches (§3.1, §4.1.1)."""

    torque: PositiveFloat                      # tau_M [N m]
    nominal_speed_rpm: Optional[PositiveFloat] = None   # omega_M [rpm], informative only
    gearbox_ratio: PositiveFloat               # rho_R [-]
    winch_diameter: PositiveFloat              # phi_W [m]

    @property
    def tension_max(self) -> float:
        """tau_max2 = 2 rho_R tau_M / phi_W [N] (§4.1.1)."""
        return 2.0 * self.gearbox_ratio * self.torque / self.winch_diameter


class Robot(_Strict):
    """Constant design parameters (Step I, §3.1).

    After validation the array attributes are read-only float arrays: ``anchors`` (m, 3) [m],
    ``stiffness`` (m,) [N/m] (``None`` for ``EA_over_length``), ``tension_min`` and
    ``tension_max`` (m,) [N].
    """

    n_cables: Optional[Annotated[int, Field(ge=1), NOT_BOOL]] = None
    anchors: Annotated[list[Vec3], Field(min_length=1), BeforeValidator(_to_list)]
    cable_diameter: PositiveFloat
    young_modulus: Optional[PositiveFloat] = None
    stiffness_model: Literal["constant", "EA_over_length"] = "constant"
    stiffness: Optional[ScalarOrList] = None
    tension_min: ScalarOrList = 0.0
    tension_max: Optional[ScalarOrList] = None
    structural_tension_max: Optional[PositiveFloat] = None
    tension_safety_factor: Optional[Annotated[float, Field(ge=1, allow_inf_nan=False), NOT_BOOL]] = None
    motor: Optional[Motor] = None

    @model_validator(mode="after")
    def _derive(self):
        anchors = np.asarray(self.anchors, dtype=float)
        m = anchors.shape[0]
        refusal = cable_count_error(m)  # before anything of size m^2 (or C(m, 5)) is made
        if refusal:
            raise ProblemError("anchors", refusal)
        if self.n_cables is not None and self.n_cables != m:
            raise ProblemError("anchors", f"has {m} rows but n_cables is {self.n_cables}")
        _set(self, "n_cables", m)
        _set(self, "anchors", _readonly(anchors))

        # two anchor points closer than the cable diameter would make the cables collide (eq. 7)
        d = np.linalg.norm(anchors[:, None, :] - anchors[None, :, :], axis=-1)
        d[np.tril_indices(m)] = np.inf
        if np.any(d < self.cable_diameter):
            i, j = np.unravel_index(np.argmin(d), d.shape)
            raise ProblemError(
                f"anchors[{j}]", f"is {d[i, j] * 1e3:.4g} mm from robot.anchors[{i}], closer than "
                f"the cable diameter {self.cable_diameter * 1e3:.4g} mm")
        if not np.sum(anchors ** 2) > 0:
            raise ProblemError("anchors", "all anchors at the platform origin: the radius of "
                                          "gyration (eqs. 20-21) would be zero")

        def per_cable(value, name):
            a = np.asarray(value, dtype=float)
            if a.ndim == 0:
                a = np.full(m, float(a))
            if a.shape != (m,):
                raise ProblemError(name, f"expected a number or {m} entries (one per cable), "
                                         f"got {a.size}")
            return a

        if self.stiffness_model == "constant":
            if self.stiffness is None:
                raise ProblemError("stiffness", "required when stiffness_model is 'constant'")
            k = per_cable(self.stiffness, "stiffness")
            for i in range(m):
                if not k[i] > 0:
                    raise ProblemError(f"stiffness[{i}]", f"must be positive [N/m], got {k[i]!r}")
            check_bound(k, "stiffness", MAX_STIFFNESS, "N/m", "cable stiffness")
            _set(self, "stiffness", _readonly(k))
        else:
            if self.stiffness is not None:
                raise ProblemError("stiffness", "not used with stiffness_model 'EA_over_length' "
                                                "(k_i = E A / l_i); remove it")
            if self.young_modulus is None:
                raise ProblemError("young_modulus", "required when stiffness_model is "
                                                    "'EA_over_length'")

        if self.young_modulus is not None:
            check_bound(self.young_modulus, "young_modulus", MAX_YOUNG_MODULUS, "Pa",
                        "Young modulus")
        check_bound(self.cable_diameter, "cable_diameter", MAX_DIAMETER, "m", "cable diameter")
        if self.structural_tension_max is not None:
            check_bound(self.structural_tension_max, "structural_tension_max", MAX_FORCE, "N",
                        "cable tension")
        if self.motor is not None:
            for f, hi, unit, what in (("torque", MAX_TORQUE, "N m", "motor torque"),
                                      ("gearbox_ratio", MAX_GEARBOX_RATIO, "", "gearbox ratio"),
                                      ("winch_diameter", MAX_DIAMETER, "m", "winch diameter")):
                check_bound(getattr(self.motor, f), f"motor.{f}", hi, unit, what)
        tmin = per_cable(self.tension_min, "tension_min")
        check_bound(tmin, "tension_min", MAX_FORCE, "N", "cable tension")
        for i in range(m):
            if tmin[i] < 0:
                raise ProblemError(f"tension_min[{i}]", f"must be >= 0 [N], got {tmin[i]!r}")

        derived = self.motor is not None or self.structural_tension_max is not None
        if self.tension_safety_factor is not None and self.structural_tension_max is None:
            raise ProblemError("tension_safety_factor", "needs structural_tension_max")
        if self.tension_max is not None:
            if derived:
                raise ProblemError("tension_max", "give either tension_max or the data it is "
                                                  "computed from (motor, structural_tension_max), "
                                                  "not both")
            tmax = per_cable(self.tension_max, "tension_max")
            check_bound(tmax, "tension_max", MAX_FORCE, "N", "cable tension")
        elif derived:
            limits = [x for x in (self.tension_max1, self.tension_max2) if x is not None]
            tmax = np.full(m, min(limits))  # tau_max = min(tau_max1, tau_max2), eq. 5
        else:
            raise ProblemError("tension_max", "required: give tension_max, or motor and/or "
                                              "structural_tension_max")
        name = "tension_max" if self.tension_max is not None else "tension_max (computed)"
        for i in range(m):
            if not tmax[i] > 0:
                raise ProblemError(f"{name}[{i}]", f"must be positive [N], got {tmax[i]!r}")
            if not tmax[i] > tmin[i]:
                raise ProblemError(f"{name}[{i}]", f"must exceed tension_min[{i}] = {tmin[i]!r}")
        _set(self, "tension_min", _readonly(tmin))
        _set(self, "tension_max", _readonly(tmax))
        return self

    @property
    def tension_max1(self) -> Optional[float]:
        """Structural limit tau_max1 = structural_tension_max / k_s1 [N] (§3.5.1), or None."""
        if self.structural_tension_max is None:
            return None
        return self.structural_tension_max / (self.tension_safety_factor or 1.0)

    @property
    def tension_max2(self) -> Optional[float]:
        """Motor limit tau_max2 = 2 rho_R tau_M / phi_W [N] (§4.1.1), or None."""
        return None if self.motor is None else self.motor.tension_max

    @property
    def cable_area(self) -> float:
        """Cable cross-section A = pi phi_c^2 / 4 [m^2]."""
        return math.pi * self.cable_diameter ** 2 / 4.0

    @property
    def radius_of_gyration(self) -> float:
        """r_g with r_g^2 = (1/m) sum_i ||b_i^p||^2 [m], the normalization of eqs. 20-21."""
        return float(np.sqrt(np.mean(np.sum(np.asarray(self.anchors) ** 2, axis=1))))

    def cable_stiffness(self, lengths: Any) -> np.ndarray:
        """Axial stiffness k_i of every cable [N/m] (§2.3).

        Parameters
        ----------
        lengths : array_like, shape (..., m)
            Cable lengths l_i [m]; must be positive and finite for ``EA_over_length``.

        Returns
        -------
        ndarray, shape (..., m)
            ``stiffness`` broadcast (model ``constant``) or ``E A / l_i`` with
            ``A = pi phi_c^2 / 4`` (model ``EA_over_length``).
        """
        lengths = np.asarray(lengths, dtype=float)
        m = self.n_cables
        if lengths.ndim == 0 or lengths.shape[-1] != m:
            raise ProblemError("lengths", f"expected shape (..., {m}), got {lengths.shape}")
        if self.stiffness_model == "constant":
            return np.broadcast_to(self.stiffness, lengths.shape).copy()
        if not np.all(np.isfinite(lengths) & (lengths > 0)):
            raise ProblemError("lengths", "must be positive and finite [m] for the "
                                          "'EA_over_length' stiffness model")
        return self.young_modulus * self.cable_area / lengths
