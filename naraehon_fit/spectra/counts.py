"""Raw spectrometer counts -> reflectance factor with a dark and a white reference, and the counts' noise model."""

from __future__ import annotations

import dataclasses

import numpy as np
from jaxtyping import Float

__all__ = ["CountsNoise", "reduce_counts"]


@dataclasses.dataclass(frozen=True)
class CountsNoise:
    """Noise model of a CCD spectrometer's counts, for the standard deviation of a reduced reflectance.

    The variance of one recorded value X (counts, average of N scans) is
    ``(max(X - bias_counts, 0) / gain_e_per_count + read_noise_counts**2) / N``
    (shot noise of the photo-electrons above the electronic bias, plus read noise). N comes from the file's
    ``Scans to average`` (OceanView) or ``Spectra Averaged`` (SpectraSuite) header, 1 if absent.

    **Arguments:** ``gain_e_per_count`` (e-/count, > 0), ``read_noise_counts`` (counts), ``bias_counts`` (counts).
    """

    gain_e_per_count: float
    read_noise_counts: float
    bias_counts: float = 0.0

    def variance(self, counts: Float[np.ndarray, " n"], scans: int) -> Float[np.ndarray, " n"]:
        """The variance (counts^2) of ``counts``, each the average of ``scans`` scans."""
        above = np.maximum(np.asarray(counts, dtype=np.float64) - self.bias_counts, 0.0)
        return (above / self.gain_e_per_count + self.read_noise_counts**2) / max(int(scans), 1)


def reduce_counts(
    sample: Float[np.ndarray, " n"],
    dark: Float[np.ndarray, " n"],
    white: Float[np.ndarray, " n"],
    r_white: Float[np.ndarray, " n"] | float,
    *,
    noise: CountsNoise | None = None,
    scans: tuple[int, int, int] = (1, 1, 1),
) -> tuple[Float[np.ndarray, " n"], Float[np.ndarray, " n"] | None]:
    r"""Reflectance factor from raw counts, :math:`R = (S - D)/(W - D)\,R_{white}(\lambda)`, and its standard
    deviation by first-order propagation of the counts noise of S, D and W (independent) when ``noise`` is given:
    :math:`\partial R/\partial S = R_w/(W-D)`, :math:`\partial R/\partial W = -R/(W-D)`,
    :math:`\partial R/\partial D = R_w (S-W)/(W-D)^2`.

    **Arguments:**

    - ``sample``, ``dark``, ``white``: counts S, D, W on the same wavelengths (the caller has checked W > D).
    - ``r_white``: the white reference's reflectance factor, a constant or per wavelength.
    - ``noise``: the counts noise model, or None for no standard deviation.
    - ``scans``: scans averaged in (sample, dark, white).

    **Returns:** ``(R, std)``; ``std`` is None without ``noise``.
    """
    S, D, W = (np.asarray(a, dtype=np.float64) for a in (sample, dark, white))
    rw = np.asarray(r_white, dtype=np.float64)
    den = W - D
    R = (S - D) / den * rw
    if noise is None:
        return R, None
    vs, vd, vw = (noise.variance(a, n) for a, n in zip((S, D, W), scans))
    var = (rw / den) ** 2 * vs + (R / den) ** 2 * vw + (rw * (S - W) / den**2) ** 2 * vd
    return R, np.sqrt(var)
