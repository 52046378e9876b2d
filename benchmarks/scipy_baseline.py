"""The SciPy baseline of the fit: the same model written in NumPy, fitted with scipy.optimize.least_squares
('trf', finite-difference Jacobian), i.e. what a user would otherwise write (issue 4, section 6).

Same data, same parametrisation (logit alpha' per wavelength or on the config's B-spline, log sigma_s' on the
same cubic B-spline in log lambda, the same scalar reparametrisations), same start (the fitter's data-driven start), so the
two final costs can be compared (they must agree to 1e-8 relative) and the wall times side by side.

rho_dt: the same as the package's fit. Where the fit uses the shipped table (``model.rho_dt: auto`` resolves to
``table`` for the gunjo geometry, 45/0 deg), the baseline evaluates the same table *data*
(``naraehon_fit/data/rho_dt_table.npz``: the cos axis contracted for each measurement direction, then a 2-D
Chebyshev series in (ln m, eta)) with its own NumPy code; where the fit uses the quadrature, the baseline uses
its own NumPy product quadrature (48 x 48 Gauss-Laguerre x Gauss-Legendre in slope space: close to, but not
within 1e-8 of, the package's kink-split rule near grazing). Both timings are reported: the whole command
(``fit_pigment``, compilation included, each run a fresh jit) and SciPy's run to its own convergence and to
the first point where its cost is within 1e-8 relative of the package's final cost. Two SciPy runs: 'trf' as it
comes, and 'trf' with ``x_scale='jac'`` (SciPy's remedy for badly scaled parameters). Where SciPy stops above the
package's final cost, the ratio of SciPy's time to the package's whole compiled solve (which ends lower) is a lower
bound of the compiled solve's speed-up at SciPy's cost.

    python -m benchmarks.scipy_baseline [--smoke] [--repeats N]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time

import numpy as np

# --- the forward model in NumPy (MODEL.md Eqs. 3-8, the dipole's disk integral) -----------------------------


def fresnel(c, eta):
    """Eq. (7), corrected g = sqrt(eta^2 + c^2 - 1), c in [0, 1], F = 1 under total internal reflection."""
    c, eta = np.broadcast_arrays(np.asarray(c, float), np.asarray(eta, float))
    em1 = (eta - 1.0) * (eta + 1.0)
    g2 = em1 + c * c
    ok = g2 > 0
    g = np.sqrt(np.where(ok, g2, 1.0))
    gpc = g + c
    gmc = em1 / gpc
    a = gmc / gpc
    b = (c * gpc - 1.0) / (c * gmc + 1.0)
    return np.where(ok, 0.5 * a * a * (1.0 + b * b), 1.0)


_LAG_T, _LAG_W = np.polynomial.laguerre.laggauss(48)
_LEG_X, _LEG_W = np.polynomial.legendre.leggauss(48)
_PHI = 0.5 * math.pi * (_LEG_X + 1.0)
_WPHI = 0.5 * math.pi * _LEG_W


def rho_dt(cos_o, m, eta):
    """Eq. (3) for the unit-normalised Beckmann distribution, by the same Gauss-Laguerre x Gauss-Legendre rule
    in slope space as the package (48 x 48 nodes). m, eta: arrays broadcast together."""
    m = np.asarray(m, float)[..., None, None]
    eta = np.asarray(eta, float)[..., None, None]
    c = float(cos_o)
    s = math.sqrt(max((1 - c) * (1 + c), 0.0))
    tau = _LAG_T[:, None]
    cos_h = 1.0 / np.sqrt(1.0 + m * m * tau)
    sin_h = m * np.sqrt(tau) * cos_h
    o_h = s * sin_h * np.cos(_PHI)[None, :] + c * cos_h
    cos_i = 2.0 * o_h * cos_h - c
    g = np.maximum(np.minimum(np.minimum(o_h / (c * cos_h), 2.0), 2.0 * cos_i / c), 0.0)
    g = np.where(o_h > 0, g, 0.0)
    f = fresnel(np.clip(o_h, 0.0, 1.0), eta)
    inner = np.sum(f * g * _WPHI[None, :], axis=-1)
    return 1.0 - np.sum(inner * _LAG_W, axis=-1) / math.pi


class NumpyTable:
    """rho_dt from the package's table data (see the module docstring), evaluated in NumPy. m > 0 any: the
    table's ln m range [ln 1e-4, ln 1000], below it the m -> 0 value, above it 1 - rho_dt scaled by (1000/m)^2
    (the package's limits, MODEL.md / naraehon_fit/physics/rho_dt_table.py)."""

    def __init__(self):
        from naraehon_fit.physics.rho_dt_table import _table

        t = _table()
        self.coefs, self.c_edges = t["coefs"], t["c_edges"]
        self.lnm_edges, self.eta_edges = t["lnm_edges"], t["eta_edges"]
        self.n = self.coefs.shape[-1]
        self._by_cos: dict[float, np.ndarray] = {}

    @staticmethod
    def _cheb(x, n):
        t = [np.ones_like(x), x]
        for _ in range(n - 2):
            t.append(2.0 * x * t[-1] - t[-2])
        return np.stack(t[:n], axis=-1)

    @staticmethod
    def _locate(v, edges):
        i = np.clip(np.searchsorted(edges[1:-1], v, side="right"), 0, edges.size - 2)
        return i, 2.0 * (v - edges[i]) / (edges[i + 1] - edges[i]) - 1.0

    def _contracted(self, c: float) -> np.ndarray:
        if c not in self._by_cos:
            i, x = self._locate(np.asarray(c), self.c_edges)
            self._by_cos[c] = np.einsum("abijk,i->abjk", self.coefs[int(i)], self._cheb(np.asarray(x), self.n))
        return self._by_cos[c]

    def __call__(self, cos_o, m, eta):
        co = self._contracted(float(cos_o))
        m, eta = np.broadcast_arrays(np.asarray(m, float), np.asarray(eta, float))
        lo, hi = math.exp(self.lnm_edges[0]), math.exp(self.lnm_edges[-1])
        mt = np.clip(m, lo, hi)
        tail = np.where(m > hi, (hi / np.maximum(m, hi)) ** 2, 1.0)
        im, xm = self._locate(np.log(mt), self.lnm_edges)
        ie, xe = self._locate(eta, self.eta_edges)
        val = np.einsum("...jk,...j,...k->...", co[im, ie], self._cheb(xm, self.n), self._cheb(xe, self.n))
        return 1.0 - (1.0 - val) * tail


def torrance_sparrow_rf(wi, wo, m, eta):
    """pi f_r, Eqs. (5)-(8): reflectance factor of the specular lobe."""
    h = wi + wo
    h = h / np.linalg.norm(h)
    nh, oh, ci, co = h[2], float(wo @ h), wi[2], wo[2]
    tan2 = (1 - nh * nh) / (nh * nh)
    d = np.exp(-tan2 / (m * m)) / (math.pi * m * m * nh**4)
    g = min(1.0, 2 * nh * co / oh, 2 * nh * ci / oh)
    return math.pi * d * g * fresnel(oh, eta) / (4 * ci * co)


def _dipole_sources(sigma_a, sigma_s, eta):
    """alpha', sigma_tr and the depths (z_r, z_v) of the real and virtual sources of Eq. (4)."""
    sigma_t = sigma_a + sigma_s
    fdr = -1.440 / eta**2 + 0.710 / eta + 0.668 + 0.0636 * eta
    A = (1 + fdr) / (1 - fdr)
    zr = 1 / sigma_t
    return sigma_s / sigma_t, np.sqrt(3 * sigma_a * sigma_t), (zr, zr * (1 + 4 * A / 3))


def dipole_disk(a, sigma_a, sigma_s, eta):
    """(alpha'/2) sum_z [e^{-s z} - z e^{-s d}/d], d = sqrt(a^2 + z^2), in the package's cancellation-free form."""
    alpha, s_tr, (zr, zv) = _dipole_sources(sigma_a, sigma_s, eta)
    out = 0.0
    for z in (zr, zv):
        d = np.sqrt(a * a + z * z)
        dmz = a * a / (d + z)
        e = np.exp(-s_tr * z)
        out = out + e * dmz / d - (z / d) * e * np.expm1(-s_tr * dmz)
    return 0.5 * alpha * out


def _sigmoid(u):
    return 0.5 * (1.0 + np.tanh(0.5 * u))


class NumpyModel:
    """Residuals of the package's parametrisation (alpha' per wavelength or on a B-spline, B-spline sigma_s',
    scalar eta, no instrument scales)."""

    def __init__(self, problem):
        p = problem.param
        m = p.model
        if m.eta_model != "scalar" or p.n_scales:
            raise SystemExit("the baseline implements scalar eta without instrument scales only")
        self.p, self.m, self.prob = p, m, problem
        self.y, self.w = problem.y, problem.weight
        self.d = problem.d_um
        self.geoms = [mm.geometry for mm in problem.measurements]
        self.rho_dt_method = problem.rho_dt_method
        self.rho_dt = NumpyTable() if problem.rho_dt_method == "table" else rho_dt
        if any(g.kind != "bidirectional" for g in self.geoms):
            raise SystemExit("the baseline implements bidirectional geometries only")

    def _scalar(self, theta, name):
        m = self.m
        if name in m.fixed:
            return m.fixed[name]
        u = theta[self.p.slices[name]][0]
        if name == "m_ref":
            lo, hi = math.log(m.m_ref_bounds.lo), math.log(m.m_ref_bounds.hi)
            return math.exp(lo + (hi - lo) * _sigmoid(u))
        b = getattr(m, f"{name}_bounds")
        return b.lo + (b.hi - b.lo) * _sigmoid(u)

    def predict(self, theta):
        p, m = self.p, self.m
        a = theta[p.slices["logit_albedo"]]
        if p.basis is not None:  # alpha' on a B-spline (model.spectral_basis: bspline), as the package
            a = p.basis @ a
        s = theta[p.slices["log_sigma_s"]]
        if p.basis_s is not None:
            s = p.basis_s @ s
        b = m.sigma_s_bounds_per_mm
        lo, hi = math.log(b.lo), math.log(b.hi)
        sigma_s = np.exp(lo + (hi - lo) * _sigmoid(s))
        sigma_a = sigma_s * np.exp(-a)
        eta = self._scalar(theta, "eta")
        m_ref = self._scalar(theta, "m_ref")
        beta = self._scalar(theta, "beta")
        law = m.grain_law
        k = 1.0 if law == "paper" else (self._scalar(theta, "k") if law == "power" else 0.0)
        gamma = self._scalar(theta, "gamma") if law == "scattering" else 0.0
        out = np.empty_like(self.y)
        for j, (d, g) in enumerate(zip(self.d, self.geoms)):
            rough = m_ref * (d / p.d_ref_um) ** beta
            wi, wo = g.directions()
            ss = sigma_s * (p.d_ref_um / d) ** gamma
            dark = (p.d_ref_um / d) ** k
            if g.wide:
                diffuse = _total(sigma_a, ss, eta)
            else:
                diffuse = dipole_disk(g.spot_radius_mm, sigma_a, ss, eta)
            t = self.rho_dt(wi[2], rough, eta) * self.rho_dt(wo[2], rough, eta)
            out[j] = torrance_sparrow_rf(wi, wo, rough, eta) + dark * t * diffuse
        return out

    def residuals(self, theta):
        return ((self.predict(theta) - self.y) * self.w).ravel()


def _total(sigma_a, sigma_s, eta):
    alpha, s_tr, (zr, zv) = _dipole_sources(sigma_a, sigma_s, eta)
    return 0.5 * alpha * (np.exp(-s_tr * zr) + np.exp(-s_tr * zv))


def _problem(smoke: bool):
    import warnings

    from naraehon_fit.config import load_config
    from naraehon_fit.fit import prepare

    cfg = load_config("configs/gunjo.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ms = cfg.load_measurements()
    fit = cfg.fit
    if smoke:
        # 5 grains x 13 wavelengths: small (here trf from the same start stops in a local minimum, cost 94.24, as
        # Levenberg-Marquardt does, where the package's Dogleg reaches 15.06 after 1103 steps)
        # (alpha' per wavelength: the smoke grid is too coarse for the config's 12-coefficient B-spline)
        ms = ms[::2]
        fit = fit.model_copy(update={"wavelength_nm": fit.wavelength_nm.model_copy(update={"step": 25.0})})
        cfg = cfg.model_copy(update={"model": cfg.model.model_copy(update={"spectral_basis": "grid"})})
    return cfg, ms, fit, prepare(ms, cfg.model, fit)


def run(smoke: bool = False, repeats: int = 5) -> dict:
    import jax
    import jax.numpy as jnp
    from scipy.optimize import least_squares

    from naraehon_fit.fit import fit_pigment
    from naraehon_fit.fit.start import start_theta as _start_theta_traced

    cfg, ms, fit, prob = _problem(smoke)
    theta0 = np.asarray(jax.jit(lambda y: _start_theta_traced(prob, fit, y))(jnp.asarray(prob.y)))
    model = NumpyModel(prob)
    # the same model: the NumPy residuals agree with the package's at the start
    r_np = model.residuals(theta0)
    r_jax = np.asarray(prob.residuals(jnp.asarray(theta0)))
    model_agreement = float(np.max(np.abs(r_np - r_jax)) / max(np.max(np.abs(r_jax)), 1e-300))

    jax_times, jax_cost = [], None
    for _ in range(1 if smoke else repeats):
        t = time.perf_counter()
        res = fit_pigment(ms, cfg.model, fit)  # a fresh jit each time: compilation included
        jax_times.append(time.perf_counter() - t)
        jax_cost = res.cost
        jax_timings = dict(res.timings)
    # the compiled solve alone (what remains once the program is compiled: a warm, in-process fit)
    from naraehon_fit.fit.solve import make_solve

    solve = make_solve(prob, fit)
    solve_args = (jnp.asarray(prob.y), jnp.asarray(prob.weight), jnp.zeros((1, prob.param.size)))
    jax.block_until_ready(solve(*solve_args))  # compile
    warm_times = []
    for _ in range(1 if smoke else repeats):
        t = time.perf_counter()
        jax.block_until_ready(solve(*solve_args))
        warm_times.append(time.perf_counter() - t)
    target = jax_cost * (1.0 + 1e-8)

    def stats(xs):
        return {"median": statistics.median(xs), "min": min(xs), "max": max(xs), "runs": len(xs)} if xs else None

    def scipy_runs(options: dict) -> dict:
        times, reach, cost, nfev, reached = [], [], None, None, None
        for _ in range(1 if smoke else repeats):
            trace = []  # (time, cost) at every residual evaluation, Jacobian columns included

            def fun(th):
                r = model.residuals(th)
                trace.append((time.perf_counter(), 0.5 * float(r @ r)))  # noqa: B023 (used within this iteration)
                return r

            t = time.perf_counter()
            sol = least_squares(
                fun, theta0, jac="2-point", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200000, **options
            )
            times.append(time.perf_counter() - t)
            cost, nfev = float(sol.cost), int(sol.nfev)
            hit = next(((tt, c) for tt, c in trace if c <= target), None)
            if hit is not None:
                reach.append(hit[0] - t)
                reached = hit[1]
        rel = abs(cost - jax_cost) / jax_cost
        t_scipy = statistics.median(times)
        return {
            "options": {"method": "trf", **options},
            "fit_s": stats(times) | {"nfev": nfev, "what": "to its own convergence (x/f/gtol 1e-12)"},
            "cost": cost,
            "to_jax_cost_s": stats(reach),
            "first_cost_within_1e-8": reached,
            "final_cost_rel_diff": rel,
            "same_final_cost_1e-8": bool(rel <= 1e-8 or reach),
            "speedup": t_scipy / statistics.median(jax_times),
            "speedup_to_same_cost": statistics.median(reach) / statistics.median(jax_times) if reach else None,
            "speedup_compiled_solve_to_same_cost": (
                statistics.median(reach) / statistics.median(warm_times) if reach else None
            ),
            # Where SciPy never gets down to the package's cost but the package ends at or below SciPy's: the
            # package's whole compiled solve bounds its time to reach SciPy's final cost from above, so this
            # ratio bounds the compiled solve's speed-up at SciPy's cost from below.
            "speedup_compiled_solve_to_scipy_cost_at_least": (
                t_scipy / statistics.median(warm_times) if jax_cost <= cost * (1 + 1e-8) else None
            ),
        }

    # 'trf' with the default scaling: what the issue names; with x_scale='jac': SciPy's documented remedy for
    # badly scaled parameters, which a user meeting a bad local minimum would try next.
    variants = [scipy_runs({}), scipy_runs({"x_scale": "jac"})]
    first = variants[0]
    out = {
        "smoke": smoke,
        "n_parameters": prob.param.size,
        "n_data": prob.n_data,
        "rho_dt": (
            f"{prob.rho_dt_method}: "
            + (
                "the package's table data (rho_dt_table.npz) evaluated in NumPy by this script"
                if prob.rho_dt_method == "table"
                else "this script's own NumPy 48x48 quadrature"
            )
        ),
        "fit_solver": fit.solver,
        "numpy_vs_jax_residuals_rel": model_agreement,
        "jax_fit_s": stats(jax_times)
        | {"what": "fit_pigment in-process, fresh jit each run: trace + compile + solve + covariance"},
        "jax_fit_timings_last_run": jax_timings,
        "jax_compiled_solve_s": stats(warm_times)
        | {"what": "the compiled solve alone (start, every solver, residuals and Jacobian at the solution), warm"},
        "jax_cost": jax_cost,
        "scipy_cost": first["cost"],  # 'trf' as it comes (the baseline); every variant below
        "scipy": variants,
        "speedup": first["speedup"],
        "target": "speedup >= 20 (issue 4 section 6)",
        "load_average": "/".join(f"{x:.1f}" for x in __import__("os").getloadavg()),
    }
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="tiny problem, one run each")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    print(json.dumps(run(args.smoke, args.repeats), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
