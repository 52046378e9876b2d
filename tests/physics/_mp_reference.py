"""Independent high-precision references for the forward model, written in mpmath from MODEL.md's equations in
their textbook form (no stable rewrites: 50 significant digits absorb the cancellations).

Nothing here imports naraehon_fit: these are the truths the tests compare the library against.
"""

from __future__ import annotations

import functools

import mpmath as mp

mp.mp.dps = 50

# The index above which the library replaces Jensen's polynomial F_dr by the exact hemispherical average of the
# Fresnel reflectance; the tests check that the two agree there (a root of fit - exact found by mpmath).
ETA_FDR_SWITCH = mp.mpf("1.986050961701865672")


def mpf(x):
    """An mpf of a float input (exactly its binary value), or the mpf itself."""
    return x if isinstance(x, mp.mpf) else mp.mpf(float(x))


def fresnel(c, eta):
    """Eq. (7) with g = sqrt(eta^2 + c^2 - 1); for c < 0 incidence from inside (index 1/eta); TIR gives 1."""
    c, eta = mpf(c), mpf(eta)
    if c < 0:
        c, eta = -c, 1 / eta
    if eta == 1 and c > 0:
        return mp.mpf(0)  # no interface (at 50 digits g - c would leave a 1e-100 residue)
    g2 = eta**2 + c**2 - 1
    if g2 <= 0:
        return mp.mpf(1)
    g = mp.sqrt(g2)
    if g + c == 0:
        return mp.mpf(1)
    return (g - c) ** 2 / (2 * (g + c) ** 2) * (1 + (c * (g + c) - 1) ** 2 / (c * (g - c) + 1) ** 2)


def beckmann(c, m, normalization="unit"):
    """Eq. (8): exp(-tan^2(delta)/m^2) / (m^2 cos^4 delta), times 1/pi for 'unit'; 0 for n.h <= 0."""
    c, m = mpf(c), mpf(m)
    if c <= 0:
        return mp.mpf(0)
    tan2 = (1 - c**2) / c**2
    d = mp.exp(-tan2 / m**2) / (m**2 * c**4)
    return d / mp.pi if normalization == "unit" else d


def vcavity(nh, no, ni, oh):
    """Eq. (6), clamped below at 0; 0 for o.h <= 0."""
    nh, no, ni, oh = mpf(nh), mpf(no), mpf(ni), mpf(oh)
    if oh <= 0:
        return mp.mpf(0)
    return max(mp.mpf(0), min(mp.mpf(1), 2 * nh * no / oh, 2 * nh * ni / oh))


def torrance_sparrow(wi, wo, m, eta, normalization="unit"):
    """Eq. (5) from the two direction vectors (normal +z), 0 below the horizon."""
    wi = [mpf(x) for x in wi]
    wo = [mpf(x) for x in wo]
    if wi[2] <= 0 or wo[2] <= 0:
        return mp.mpf(0)
    s = [a + b for a, b in zip(wi, wo)]
    norm = mp.sqrt(sum(x * x for x in s))
    h = [x / norm for x in s]
    oh = sum(a * b for a, b in zip(wo, h))
    d = beckmann(h[2], m, normalization)
    g = vcavity(h[2], wo[2], wi[2], oh)
    f = fresnel(oh, eta)
    return d * g * f / (4 * wi[2] * wo[2])


def fdr_fit(eta):
    eta = mpf(eta)
    return -mp.mpf("1.440") / eta**2 + mp.mpf("0.710") / eta + mp.mpf("0.668") + mp.mpf("0.0636") * eta


@functools.cache
def _fdr_exact_cached(eta: float):
    eta = mpf(eta)
    fbar = 2 * mp.quad(lambda mu: fresnel(mu, eta) * mu, [0, 1])
    return 1 - (1 - fbar) / eta**2


def fdr_exact(eta):
    """Internal diffuse Fresnel reflectance 1 - (1 - 2 int_0^1 F(mu) mu dmu)/eta^2, by quadrature of Eq. (7)."""
    return _fdr_exact_cached(float(eta)) if not isinstance(eta, mp.mpf) else _fdr_exact_cached.__wrapped__(eta)


def fdr(eta):
    """F_dr as the library defines it: Jensen's fit up to ETA_FDR_SWITCH, the exact value above."""
    return fdr_fit(eta) if mpf(eta) <= ETA_FDR_SWITCH else fdr_exact(eta)


def dipole_parts(sigma_a, sigma_s, eta):
    sa, ss = mpf(sigma_a), mpf(sigma_s)
    st = sa + ss
    alpha = ss / st
    s_tr = mp.sqrt(3 * sa * st)
    f = fdr(eta)
    a_ = (1 + f) / (1 - f)
    z_r = 1 / st
    z_v = z_r + 4 * a_ * (1 / (3 * st))
    return alpha, s_tr, z_r, z_v


def dipole_profile(r, sigma_a, sigma_s, eta):
    """Eq. (4), textbook form."""
    alpha, s_tr, z_r, z_v = dipole_parts(sigma_a, sigma_s, eta)
    r = mpf(r)
    total = 0
    for z in (z_r, z_v):
        d = mp.sqrt(r**2 + z**2)
        total += z * (1 + s_tr * d) * mp.exp(-s_tr * d) / d**3
    return alpha / (4 * mp.pi) * total


def dipole_disk(a, sigma_a, sigma_s, eta):
    """MODEL.md's closed form, textbook: (alpha'/2) sum_z [e^{-s z} - z e^{-s d}/d], d = sqrt(a^2 + z^2)."""
    alpha, s_tr, z_r, z_v = dipole_parts(sigma_a, sigma_s, eta)
    a = mpf(a)
    total = 0
    for z in (z_r, z_v):
        d = mp.sqrt(a**2 + z**2)
        total += mp.exp(-s_tr * z) - z * mp.exp(-s_tr * d) / d
    return alpha / 2 * total


def dipole_total(sigma_a, sigma_s, eta):
    alpha, s_tr, z_r, z_v = dipole_parts(sigma_a, sigma_s, eta)
    return alpha / 2 * (mp.exp(-s_tr * z_r) + mp.exp(-s_tr * z_v))


def total_from_albedo(alpha, eta):
    """The total as a function of alpha' (sigma_a = 1 - alpha', sigma_s' = alpha' in units of sigma_t')."""
    alpha = mp.mpf(alpha)
    f = fdr(eta)
    a_ = (1 + f) / (1 - f)
    u = mp.sqrt(3 * (1 - alpha))
    return alpha / 2 * (mp.exp(-u) + mp.exp(-(1 + 4 * a_ / 3) * u))


def albedo_from_total(total, eta):
    """alpha' with total_from_albedo(alpha') = total, by a bracketed root search at 50 digits in
    u = sqrt(3(1 - alpha')) (the total is smooth and decreasing in u on [0, sqrt 3])."""
    total = mp.mpf(total)
    f = fdr(eta)
    kappa = 1 + 4 * (1 + f) / (1 - f) / 3

    def g(u):
        return (1 - u**2 / 3) / 2 * (mp.exp(-u) + mp.exp(-kappa * u)) - total

    if total == 1:
        return mp.mpf(1)
    u = mp.findroot(g, (mp.mpf(0), mp.sqrt(3)), solver="illinois")
    return 1 - u**2 / 3
