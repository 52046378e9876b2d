"""Independent reference integrations of Eq. (3), rho_dt = 1 - int f_r cos(theta_i) d(omega_i), in numpy/scipy.

Used by ``tests/physics/test_rho_dt.py`` (as the truth the library is tested against) and by ``bench_rho_dt`` (for the
error column). Nothing here calls the library's integration code: the BRDF, Eqs. (5)-(8), is re-implemented below
(unit-normalised Beckmann, corrected Fresnel ``g``; MODEL.md).

Two routes, which must agree with each other before either is trusted:

(a) :func:`reflected_incident` integrates f_r(o, i) cos(theta_i) over incident directions
    (theta_i in [0, pi/2], relative azimuth dphi in [0, pi], twice by symmetry), nested adaptive ``scipy.quad``.
    The visibility cut-off cos(theta_i) > 0 is the edge of this domain. The kinks of the V-cavity min() lie
    where G_o = 2(n.h)(n.o)/(o.h) = 1, at cos(dphi) = (2c^2 - 1 + c c_i)/(s s_i), and where
    G_i = 2(n.h)(n.i)/(o.h) = 1, at cos(dphi) = (cos 2theta_i + c c_i)/(s s_i) (c, s: cos, sin of theta_o),
    and G_o = G_i on theta_i = theta_o. The azimuthal integral is split at those kinks; the polar one where a
    kink curve touches dphi = 0 or pi (theta_i = pi - 3theta_o, 3theta_o - pi, (pi -+ theta_o)/3), at the
    mirror direction and around the width of the Beckmann peak.

(b) :func:`reflected_half_vector` integrates D G F (o.h)/cos(theta_o) over half vectors
    (d omega_i = 4 (o.h) d omega_h): polar angle alpha of h by adaptive ``scipy.quad``, azimuth phi of h by
    Gauss--Legendre on the pieces between the kinks. For fixed alpha, o.h = s sin(alpha) cos(phi) + c cos(alpha)
    and cos(theta_i) = 2 (o.h) cos(alpha) - c are linear in cos(phi), so every kink (cos(theta_i) = 0; G_o = 1;
    G_i = 1; G_o = G_i) is at a closed-form phi, and each piece is analytic (64 nodes: exact to rounding). The
    polar integral is split where a kink reaches phi = 0 or pi: alpha = (90 deg -+ theta_o)/3, (90 deg -+
    theta_o)/2, 90 deg - theta_o, theta_o, 45 deg; its upper end is alpha = (90 deg + theta_o)/2, beyond which
    every reflected direction is below the horizon.

Both return the reflected fraction 1 - rho_dt (unit normalisation), in float64.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from scipy import integrate

__all__ = ["brdf", "fresnel", "reflected_half_vector", "reflected_incident", "rho_dt_reference"]

_EPS = 1e-14


def fresnel(c, eta):
    """Eq. (7), g = sqrt(eta^2 + c^2 - 1), for c in (0, 1] and eta >= 1 (numpy)."""
    c = np.asarray(c, float)
    g = np.sqrt(eta * eta + c * c - 1.0)
    a = (g - c) / (g + c)
    b = (c * (g + c) - 1.0) / (c * (g - c) + 1.0)
    return 0.5 * a * a * (1.0 + b * b)


def brdf(wi, wo, m, eta):
    """Torrance--Sparrow f_r, Eq. (5), with the unit Beckmann D (Eq. 8 with 1/pi) and G of Eq. (6) (numpy)."""
    wi = np.asarray(wi, float)
    wo = np.asarray(wo, float)
    ci, co = wi[..., 2], wo[..., 2]
    h = wi + wo
    h = h / np.linalg.norm(h, axis=-1, keepdims=True)
    nh = h[..., 2]
    oh = np.sum(wo * h, axis=-1)
    tan2 = (1.0 - nh * nh) / (nh * nh)
    d = np.exp(-tan2 / (m * m)) / (math.pi * m * m * nh**4)
    g = np.minimum(1.0, np.minimum(2 * nh * co / oh, 2 * nh * ci / oh))
    f = fresnel(oh, eta)
    return np.where((ci > 0) & (co > 0), d * g * f / (4 * ci * co), 0.0)


def _in(points, lo, hi):
    pts = sorted({float(p) for p in points if lo + 1e-12 < p < hi - 1e-12})
    return pts


def _incident_inner(ti: float, theta_o: float, m: float, eta: float, tol: float) -> float:
    """int_0^{2 pi} f_r(o, i) cos(theta_i) sin(theta_i) d(dphi) at incident polar angle ti."""
    c, s = math.cos(theta_o), math.sin(theta_o)
    wo = np.array([s, 0.0, c])
    si, ci = math.sin(ti), math.cos(ti)

    def integrand(dphi):
        wi = np.array([si * math.cos(dphi), si * math.sin(dphi), ci])
        return float(brdf(wi, wo, m, eta)) * ci * si

    if s * si < 1e-300:
        return 2.0 * math.pi * integrand(0.0)
    kinks = []
    for num in (2 * c * c - 1 + c * ci, math.cos(2 * ti) + c * ci):
        u = num / (s * si)
        if -1 < u < 1:
            kinks.append(math.acos(u))
    # The Beckmann peak around the mirror direction dphi = pi: a tilt d of h out of the plane of incidence
    # turns i by ~ 2 d (o.h) / sin(theta_i), with o.h = cos((theta_o + theta_i)/2) in the plane: the lobe
    # narrows in azimuth towards grazing angles. Give quad both scales.
    oh = math.cos(0.5 * (theta_o + ti))
    peak = []
    for w in (2.0 * m / max(si, 1e-3), 2.0 * m * max(oh, 1e-6) / max(si, 1e-3)):
        peak += [math.pi - k * w for k in (0.25, 0.5, 1, 2, 4, 8)]
    pts = [0.0] + _in(kinks + peak, 0.0, math.pi) + [math.pi]
    tot = 0.0
    for a, b in itertools.pairwise(pts):
        tot += integrate.quad(integrand, a, b, epsabs=tol * 1e-2, epsrel=tol, limit=400)[0]
    return 2.0 * tot


def reflected_incident(theta_o: float, m: float, eta: float, tol: float = 1e-13) -> float:
    """Route (a): int f_r(o, i) cos(theta_i) d omega_i over the upper hemisphere (theta_o in radians)."""
    crit = [theta_o, math.pi - 3 * theta_o, 3 * theta_o - math.pi, (math.pi - theta_o) / 3, (math.pi + theta_o) / 3]
    crit += [theta_o + k * 2 * m for k in (-8, -4, -2, -1, -0.5, 0.5, 1, 2, 4, 8)]
    pts = [0.0] + _in(crit, 0.0, math.pi / 2) + [math.pi / 2]

    # Where a kink curve touches dphi = pi it sweeps through the narrow mirror lobe as sqrt(theta_i - theta*):
    # theta_i = a + (b - a)(1 - cos(pi v))/2 turns those square roots at both ends of a piece into smooth terms.
    def mapped(v, a, b):
        return (
            0.5
            * math.pi
            * math.sin(math.pi * v)
            * (b - a)
            * _incident_inner(a + 0.5 * (b - a) * (1.0 - math.cos(math.pi * v)), theta_o, m, eta, tol)
        )

    tot = 0.0
    for a, b in itertools.pairwise(pts):
        tot += integrate.quad(mapped, 0.0, 1.0, args=(a, b), epsabs=tol * 1e-2, epsrel=tol, limit=400)[0]
    return tot


_GL_X, _GL_W = np.polynomial.legendre.leggauss(64)


def _half_vector_inner(alpha: float, c: float, s: float, eta: float) -> float:
    """int_0^pi F(o.h) G (o.h) / (cos(theta_o) cos(alpha)) dphi for a half vector at polar angle alpha."""
    ch, sh = math.cos(alpha), math.sin(alpha)
    a, b = s * sh, c * ch
    # Candidate kinks in o.h: cos_i = 0; G_o = 1; G_i = 1; G_o = G_i (cos_i = cos_o).
    xs = [c / (2 * ch), 2 * c * ch, c / ch]
    if 4 * ch * ch - 1 > 0:
        xs.append(2 * ch * c / (4 * ch * ch - 1))
    phis = [0.0, math.pi]
    if a > 0:
        for x in xs:
            u = (x - b) / a
            if -1 < u < 1:
                phis.append(math.acos(u))
    phis = np.array(sorted(phis))
    tot = 0.0
    for lo, hi in itertools.pairwise(phis):
        if hi - lo <= 0:
            continue
        phi = 0.5 * (hi + lo) + 0.5 * (hi - lo) * _GL_X
        oh = a * np.cos(phi) + b
        ci = 2 * oh * ch - c
        ok = (ci > 0) & (oh > 0)
        ohs = np.where(ok, oh, 1.0)
        g = np.minimum(1.0, np.minimum(2 * ch * c / ohs, 2 * ch * ci / ohs))
        val = np.where(ok, fresnel(np.clip(ohs, 1e-300, 1.0), eta) * g * ohs / (c * ch), 0.0)
        tot += 0.5 * (hi - lo) * np.dot(_GL_W, val)
    return tot


def reflected_half_vector(theta_o: float, m: float, eta: float, tol: float = 1e-13) -> float:
    """Route (b): int D G F (o.h) / cos(theta_o) d omega_h (theta_o in radians, strictly below pi/2)."""
    c, s = math.cos(theta_o), math.sin(theta_o)

    def outer(alpha):
        ch = math.cos(alpha)
        t = math.tan(alpha)
        d = math.exp(-(t * t) / (m * m)) / (math.pi * m * m * ch**4)
        return 2.0 * d * math.sin(alpha) * ch * _half_vector_inner(alpha, c, s, eta)

    q = math.pi / 2
    a_max = min(0.5 * (q + theta_o), math.atan(m * math.sqrt(45.0)))
    crit = [(q - theta_o) / 3, (q - theta_o) / 2, q - theta_o, (q + theta_o) / 3, q / 2, theta_o]
    crit += [math.atan(m * k) for k in (0.25, 0.5, 1, 1.5, 2, 3, 4, 5)]
    pts = [0.0] + _in(crit, 0.0, a_max) + [a_max]
    tot = 0.0
    for lo, hi in itertools.pairwise(pts):
        tot += integrate.quad(outer, lo, hi, epsabs=tol * 1e-2, epsrel=tol, limit=400)[0]
    return tot


def rho_dt_reference(theta_deg, m, eta, route: str = "half_vector") -> np.ndarray:
    """1 - reflected fraction, unit normalisation, elementwise over broadcast inputs (theta in degrees)."""
    fn = reflected_half_vector if route == "half_vector" else reflected_incident
    t, mm, e = np.broadcast_arrays(np.asarray(theta_deg, float), np.asarray(m, float), np.asarray(eta, float))
    out = np.empty(t.shape)
    for idx in np.ndindex(t.shape):
        out[idx] = 1.0 - fn(math.radians(t[idx]), mm[idx], e[idx])
    return out
