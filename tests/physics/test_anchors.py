"""Published anchors for the dipole's total diffuse reflectance (Jensen et al. 2001 measured materials)."""

import numpy as np
import pytest

from naraehon_fit import optics

# sigma_s' and sigma_a in mm^-1 (R, G, B) as pbrt's SubsurfaceParameterTable carries Jensen 2001's Table;
# expected totals as stated in the project issue (marble, skin1) and appleseed's test (skin2 at eta = 1).
CASES = [
    ("marble", (2.19, 2.62, 3.00), (0.0021, 0.0041, 0.0071), 1.5, (0.830, 0.791, 0.753)),
    ("skin1", (0.74, 0.88, 1.01), (0.032, 0.17, 0.48), 1.3, (0.436, 0.227, 0.131)),
    ("skin2", (1.09, 1.59, 1.79), (0.013, 0.070, 0.145), 1.0, (0.728, 0.544, 0.441)),
]


@pytest.mark.parametrize("name,sigma_s,sigma_a,eta,expected", CASES, ids=[c[0] for c in CASES])
def test_published_total_diffuse_reflectance(name, sigma_s, sigma_a, eta, expected):
    total = np.asarray(optics.dipole_total(np.array(sigma_a), np.array(sigma_s), eta))
    # Published values are given to three decimals.
    np.testing.assert_allclose(total, expected, atol=6e-4)


@pytest.mark.parametrize("name,sigma_s,sigma_a,eta,expected", CASES, ids=[c[0] for c in CASES])
def test_anchor_inputs_reproduce_the_published_values_independently(name, sigma_s, sigma_a, eta, expected):
    """The table's coefficients and indices themselves give the published totals in an mpmath evaluation that
    shares no code with the library (so a wrong parameter row cannot pass by matching a wrong model)."""
    from tests.physics import _mp_reference as ref

    want = [float(ref.dipole_total(a, s, eta)) for a, s in zip(sigma_a, sigma_s)]
    np.testing.assert_allclose(want, expected, atol=6e-4)
    np.testing.assert_allclose(optics.dipole_total(np.array(sigma_a), np.array(sigma_s), eta), want, rtol=1e-12)


def test_appleseed_skin2_eight_bit_values():
    """appleseed stores the skin2 (eta = 1) totals as 8-bit 185, 138, 112 (truncated, not rounded)."""
    _, sigma_s, sigma_a, eta, _ = CASES[2]
    total = np.asarray(optics.dipole_total(np.array(sigma_a), np.array(sigma_s), eta))
    assert tuple(np.floor(255 * total).astype(int)) == (185, 138, 112)
