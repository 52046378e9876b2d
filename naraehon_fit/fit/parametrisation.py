"""The map between the fit's unconstrained vector theta and the pigment's physical parameters (MODEL.md).

theta is laid out as

* the spectral blocks: logit alpha'(lambda) (the reduced albedo at the reference grain size) and the
  unconstrained log sigma_s'(lambda) (a sigmoid in log onto ``sigma_s_bounds_per_mm``), each per wavelength or
  per coefficient of a cubic B-spline in log(lambda); sigma_a = sigma_s' (1 - alpha')/alpha' follows, positive
  by construction;
* the scalars: eta (or the Cauchy A, B), the roughness law's m_ref and beta, and the grain law's exponent (if
  it fits one), each through a scaled sigmoid onto its open interval (m_ref uniform in log);
* optional instrument scales (nuisance, uniform in log).

Which exponent a grain law fits, and what it fixes, the law object says
(:func:`naraehon_fit.physics.grains.get_law`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from naraehon_fit.errors import InputError
from naraehon_fit.fit.options import ModelOptions
from naraehon_fit.fit.transforms import bounded, bspline_basis, log_bounded, log_unbounded, unbounded
from naraehon_fit.physics.grains import GrainLaw, get_law
from naraehon_fit.physics.pigment import PigmentParameters

__all__ = [
    "AT_BOUND_TOL",
    "DESCRIPTIONS",
    "ETA_B_BOUNDS",
    "NEUTRAL_EXPONENTS",
    "RELEASE_LIMIT",
    "UNITS",
    "Parametrisation",
    "scalar_names",
]

# Open interval of the Cauchy coefficient B of eta(lambda) = A + B / lambda^2, µm^2 (minerals: ~0.005--0.02).
ETA_B_BOUNDS = (0.0, 0.1)
# A bounded parameter whose sigmoid is within this of 0 or 1 is "at its bound" (|u| > 4.6: e.g. sigma_s' above
# 0.87x its upper bound in a (1e-2, 1e4) mm^-1 range, eta within 0.02 of a bound of (1, 3)). There the data push
# it against the bound, and the Jacobian's column, damped by the sigmoid's slope, says nothing of its 1 sigma.
AT_BOUND_TOL = 1e-2
#: the unconstrained coordinate u at which a sigmoid is AT_BOUND_TOL from its bound, log((1 - tol) / tol)
RELEASE_LIMIT = float(np.log((1.0 - AT_BOUND_TOL) / AT_BOUND_TOL))
# The value of each grain-law exponent (a field of PigmentParameters) under a law that does not fit it.
NEUTRAL_EXPONENTS = {"k": 1.0, "gamma": 0.0}

UNITS = {
    "sigma_a": "mm^-1",
    "sigma_s_prime": "mm^-1",
    "sigma_t": "mm^-1",
    "albedo": "1",
    "eta": "1",
    "eta_A": "1",
    "eta_B": "um^2",
    "m_ref": "1",
    "beta": "1",
    "k": "1",
    "gamma": "1",
    "scale": "1",
}

DESCRIPTIONS = {
    "sigma_a": "absorption coefficient at d_ref",
    "sigma_s_prime": "reduced scattering coefficient at d_ref",
    "sigma_t": "reduced extinction sigma_a + sigma_s' at d_ref",
    "albedo": "reduced albedo alpha' at d_ref",
    "eta": "relative refractive index",
    "eta_A": "Cauchy A of eta(lambda) = A + B/lambda^2",
    "eta_B": "Cauchy B of eta(lambda) = A + B/lambda^2 (lambda in um)",
    "m_ref": "Beckmann roughness at d_ref",
    "beta": "roughness exponent, m = m_ref (d/d_ref)^beta",
    "k": "darkening exponent, R_d (d_ref/d)^k",
    "gamma": "scattering exponent, sigma_s'(d) = sigma_s'_ref (d_ref/d)^gamma",
    "scale": "instrument scale (nuisance)",
}


def scalar_names(model: ModelOptions) -> list[str]:
    """The scalar parameters of ``model``, fixed or not: eta (or eta_A, eta_B), m_ref, beta and the grain law's
    exponent if it fits one."""
    names = ["eta"] if model.eta_model == "scalar" else ["eta_A", "eta_B"]
    names += ["m_ref", "beta"]
    exponent = get_law(model.grain_law).exponent
    if exponent is not None:
        names.append(exponent)
    return names


def _scalar_interval(model: ModelOptions, name: str) -> tuple[float, float, bool]:
    """(lo, hi, uniform in log) of the reparametrisation of the scalar ``name``."""
    if name in ("eta", "eta_A"):
        return model.eta_bounds.lo, model.eta_bounds.hi, False
    if name == "eta_B":
        return ETA_B_BOUNDS[0], ETA_B_BOUNDS[1], False
    if name == "m_ref":
        return model.m_ref_bounds.lo, model.m_ref_bounds.hi, True
    b = getattr(model, f"{name}_bounds")
    return b.lo, b.hi, False


def _spectral_basis(wl: np.ndarray, kind: str, n: int, key: str) -> tuple[np.ndarray | None, list[str]]:
    """(basis or None for the per-wavelength grid, labels of its coefficients) of one spectral block."""
    if kind == "grid":
        return None, [f"{lam:g}nm" for lam in wl]
    if n > wl.size:
        raise InputError(f"{key}={n} exceeds the {wl.size} wavelengths of the fit grid", key=f"model.{key}")
    return bspline_basis(np.log(wl), n), [f"c{i}" for i in range(n)]


@dataclasses.dataclass(frozen=True, eq=False)
class Parametrisation:
    """Map between the unconstrained vector theta and the physical parameters (static: no arrays traced).

    Attributes:
        wavelength_nm: the fit grid, nm.
        model: the model options.
        d_ref_um: the reference grain size, µm.
        n_scales: number of instrument-scale nuisance parameters.
        names: the name of every entry of theta.
        slices: block name -> its slice of theta.
        basis: the alpha' B-spline basis, (n_wl, n_basis), or None for the per-wavelength grid.
        basis_s: the sigma_s' B-spline basis, (n_wl, n_scattering_basis), or None.
    """

    wavelength_nm: np.ndarray
    model: ModelOptions
    d_ref_um: float
    n_scales: int
    names: tuple[str, ...]
    slices: dict[str, slice]
    basis: np.ndarray | None
    basis_s: np.ndarray | None

    @staticmethod
    def build(wavelength_nm: np.ndarray, model: ModelOptions, d_ref_um: float, n_scales: int) -> Parametrisation:
        """The parametrisation of ``model`` on the grid ``wavelength_nm`` (nm) with reference size ``d_ref_um``
        (µm) and ``n_scales`` instrument scales.

        Raises:
            InputError: a B-spline with more coefficients than the grid has wavelengths.
        """
        wl = np.asarray(wavelength_nm, dtype=np.float64)
        basis_a, labels_a = _spectral_basis(wl, model.spectral_basis, model.n_basis, "n_basis")
        basis_s, labels_s = _spectral_basis(wl, model.scattering_basis, model.n_scattering_basis, "n_scattering_basis")
        names: list[str] = []
        slices: dict[str, slice] = {}

        def add(block: str, labels: Sequence[str]):
            slices[block] = slice(len(names), len(names) + len(labels))
            names.extend(f"{block}[{lab}]" if len(labels) > 1 or lab else block for lab in labels)

        add("logit_albedo", labels_a)
        add("log_sigma_s", labels_s)
        for s in scalar_names(model):
            if s not in model.fixed:
                add(s, [""])
        if n_scales:
            add("scale", [str(i) for i in range(n_scales)] if n_scales > 1 else [""])
        return Parametrisation(wl, model, float(d_ref_um), n_scales, tuple(names), slices, basis_a, basis_s)

    @property
    def size(self) -> int:
        """The length of theta."""
        return len(self.names)

    @property
    def law(self) -> GrainLaw:
        """The model's grain law."""
        return get_law(self.model.grain_law)

    @staticmethod
    def _expand(basis, c):
        return c if basis is None else jnp.asarray(basis, c.dtype) @ c

    def _scalar(self, theta, name):
        m = self.model
        if name in m.fixed:
            return jnp.asarray(m.fixed[name], theta.dtype)
        u = theta[self.slices[name]][0]
        lo, hi, in_log = _scalar_interval(m, name)
        return log_bounded(u, lo, hi) if in_log else bounded(u, lo, hi)

    def eta_of(self, theta, wavelength_nm=None):
        """eta (scalar) or eta(lambda) = A + B / lambda_µm^2 (Cauchy) on ``wavelength_nm`` (default the fit grid)."""
        if self.model.eta_model == "scalar":
            return self._scalar(theta, "eta")
        wl = self.wavelength_nm if wavelength_nm is None else wavelength_nm
        lam_um = jnp.asarray(wl, theta.dtype) * 1e-3
        return self._scalar(theta, "eta_A") + self._scalar(theta, "eta_B") / (lam_um * lam_um)

    def spectral_values(self, theta) -> tuple[Array, Array]:
        """(logit alpha'(lambda), unconstrained log sigma_s'(lambda)) on the fit grid (through the bases)."""
        return (
            self._expand(self.basis, theta[self.slices["logit_albedo"]]),
            self._expand(self.basis_s, theta[self.slices["log_sigma_s"]]),
        )

    def _exponents(self, theta) -> dict[str, Array]:
        """The grain-law exponents of PigmentParameters: the law's own (fitted or fixed), the others neutral."""
        one = jnp.ones((), theta.dtype)
        values = {name: value * one for name, value in {**NEUTRAL_EXPONENTS, **self.law.fixed}.items()}
        exponent = self.law.exponent
        if exponent is not None:
            values[exponent] = self._scalar(theta, exponent)
        return values

    def to_physical(self, theta: Float[Array, " n"], spectral=None) -> tuple[PigmentParameters, Array]:
        """theta -> (PigmentParameters at d_ref, instrument scales).

        Arguments:
            theta: the unconstrained parameters, shape (n,) with n = :attr:`size`.
            spectral: optionally overrides the per-wavelength values of :meth:`spectral_values` (for the
                structured Jacobian).

        Returns:
            The parameters (sigma_a, sigma_s' in mm^-1 on the fit grid) and the scales, shape (n_scales,).
        """
        m = self.model
        a_wl, s_wl = self.spectral_values(theta) if spectral is None else spectral
        b = m.sigma_s_bounds_per_mm
        sigma_s = log_bounded(s_wl, b.lo, b.hi)
        params = PigmentParameters(
            sigma_a=sigma_s * jnp.exp(-a_wl),  # sigma_s' (1 - alpha')/alpha' with alpha' = sigmoid(a)
            sigma_s_prime=sigma_s,
            eta=self.eta_of(theta),
            m_ref=self._scalar(theta, "m_ref"),
            beta=self._scalar(theta, "beta"),
            **self._exponents(theta),
            d_ref_um=self.d_ref_um,
        )
        if self.n_scales:
            sb = m.scale_bounds
            scales = log_bounded(theta[self.slices["scale"]], sb.lo, sb.hi)
        else:
            scales = jnp.ones((0,), theta.dtype)
        return params, scales

    def quantities(self, theta) -> dict[str, Array]:
        """The reported physical quantities (name -> array), all functions of theta (for error propagation)."""
        p, scales = self.to_physical(theta)
        albedo = p.sigma_s_prime / (p.sigma_a + p.sigma_s_prime)
        q = {
            "sigma_a": p.sigma_a,
            "sigma_s_prime": p.sigma_s_prime,
            "albedo": albedo,
            "sigma_t": p.sigma_a + p.sigma_s_prime,
        }
        if self.model.eta_model == "scalar":
            q["eta"] = p.eta
        else:
            q["eta_A"] = self._scalar(theta, "eta_A")
            q["eta_B"] = self._scalar(theta, "eta_B")
            q["eta"] = p.eta
        q["m_ref"] = p.m_ref
        q["beta"] = p.beta
        exponent = self.law.exponent
        if exponent is not None:
            q[exponent] = getattr(p, exponent)
        if self.n_scales:
            q["scale"] = scales
        return q

    def at_bound(self, theta) -> dict[str, np.ndarray]:
        """Reported quantity name -> -1 / +1 where it sits at its lower / upper bound (sigmoid within
        ``AT_BOUND_TOL`` of 0 or 1), 0 inside; only for quantities with a bound of their own or derived from
        sigma_s' (sigma_a and sigma_t share its scale). alpha' in (0, 1) is not flagged: alpha' -> 1 is a physical
        limit, not a chosen bound."""
        theta = np.asarray(theta, dtype=np.float64)

        # sigmoid(u) < tol exactly where u < logit(tol): compared in u, so that no exp overflows far past a bound
        edge = math.log(AT_BOUND_TOL / (1.0 - AT_BOUND_TOL))

        def flag(u):
            u = np.asarray(u, dtype=np.float64)
            return np.where(u < edge, -1, np.where(u > -edge, 1, 0))

        s_wl = np.asarray(self.spectral_values(jnp.asarray(theta))[1])
        out = {"sigma_s_prime": flag(s_wl)}
        out["sigma_a"] = out["sigma_t"] = np.abs(out["sigma_s_prime"])  # the same wavelengths, no direction
        for name in scalar_names(self.model):
            if name in self.model.fixed or name not in self.slices:
                continue
            out[name] = flag(theta[self.slices[name]][0])
        if self.n_scales:
            out["scale"] = flag(theta[self.slices["scale"]])
        return out

    def _bounded_index(self) -> list[int]:
        """The entries of theta behind a bounded sigmoid: the log sigma_s' block, the scalars, the scales."""
        return [i for block, sl in self.slices.items() if block != "logit_albedo" for i in range(sl.start, sl.stop)]

    def pressed(self, theta) -> np.ndarray:
        """-1 / +1 for each entry of theta whose bounded sigmoid sits within ``AT_BOUND_TOL`` of its lower / upper
        bound, 0 elsewhere (alpha' is never flagged), shape (n,)."""
        u = np.asarray(theta, dtype=np.float64)
        out = np.zeros(u.shape, dtype=int)
        idx = np.asarray(self._bounded_index(), dtype=int)
        out[idx] = np.where(u[idx] < -RELEASE_LIMIT, -1, np.where(u[idx] > RELEASE_LIMIT, 1, 0))
        return out

    def released(self, theta):
        """theta with every bounded entry pulled back to the edge of the at-bound region, |u| <= RELEASE_LIMIT
        (traced).

        Where a parameter is pressed against its bound its sigmoid's slope underflows, and so does its column of
        the Jacobian: nothing computed there can say what the bound does to the other values. At the released
        point the column is the parameter's effect on the model near the bound
        (:func:`naraehon_fit.fit.uncertainty.bound_shift`).
        """
        idx = self._bounded_index()
        if not idx:
            return theta
        at = jnp.asarray(idx, dtype=int)
        return theta.at[at].set(jnp.clip(theta[at], -RELEASE_LIMIT, RELEASE_LIMIT))

    def fixed_quantities(self) -> dict[str, float]:
        """The quantities held fixed: by the options' ``fixed`` and by the grain law itself (e.g. paper's k)."""
        out = {k: float(v) for k, v in self.model.fixed.items()}
        out.update({k: float(v) for k, v in self.law.fixed.items()})
        return out

    def theta_from_physical(self, albedo, sigma_s, scalars: dict[str, float], scales) -> np.ndarray:
        """Unconstrained theta for given physical values (starts; values on a bound are moved inside).

        Arguments:
            albedo: alpha' on the fit grid; sigma_s: sigma_s' (mm^-1) on the grid or a scalar.
            scalars: name -> physical value of every free scalar.
            scales: the instrument scales, shape (n_scales,).

        Returns:
            theta, shape (n,), float64.
        """
        m = self.model
        theta = np.zeros(self.size)
        a = unbounded(np.clip(albedo, 1e-9, 1 - 1e-9), 0.0, 1.0)
        b = m.sigma_s_bounds_per_mm
        t = log_unbounded(np.broadcast_to(sigma_s, self.wavelength_nm.shape), b.lo, b.hi)
        if self.basis is not None:
            a = np.linalg.lstsq(self.basis, a, rcond=None)[0]
        if self.basis_s is not None:
            t = np.linalg.lstsq(self.basis_s, t, rcond=None)[0]
        theta[self.slices["logit_albedo"]] = a
        theta[self.slices["log_sigma_s"]] = t
        for name in scalar_names(m):
            if name in m.fixed:
                continue
            lo, hi, in_log = _scalar_interval(m, name)
            theta[self.slices[name]] = (log_unbounded if in_log else unbounded)(scalars[name], lo, hi)
        if self.n_scales:
            sb = m.scale_bounds
            theta[self.slices["scale"]] = log_unbounded(np.asarray(scales), sb.lo, sb.hi)
        return theta
