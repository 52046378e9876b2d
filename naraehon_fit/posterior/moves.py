"""emcee's proposals ("moves"): the mixture of ``posterior.moves``, our vectorised snooker move, and the number of
walkers the mixture needs.

This module imports emcee; the package imports it only when a chain is sampled.
"""

from __future__ import annotations

import emcee
import numpy as np

from naraehon_fit.errors import InputError
from naraehon_fit.posterior.options import PosteriorOptions

__all__ = ["SnookerMove", "emcee_moves", "split_sizes", "walker_count"]

# walkers of the complementary half-ensemble each kind of move draws per proposal
_PARTNERS = {"stretch": 1, "de": 2, "de_snooker": 3}


class SnookerMove(emcee.moves.RedBlueMove):
    r"""The differential-evolution snooker update (ter Braak & Vrugt 2008, Stat. Comput. 18, 435), vectorised
    over the walkers of a half-ensemble.

    For a walker x and three distinct walkers z, z1, z2 of the complementary half: e = (x - z)/|x - z|,
    x' = x + gamma e [(z1 - z2) . e], accepted with the extra factor (|x' - z| / |x - z|)^(ndim - 1) (the
    Jacobian of the polar coordinates about z: the proposal lives on the line through z and x). It is
    reversible because z1 and z2 are exchangeable (the reverse jump is the forward one with them swapped).

    Not emcee's own DESnookerMove: in emcee 3.1.6 that divides x - z by |x - z|^(1/2) instead of |x - z| and
    uses the exponent (ndim - 1)/2 (fixed upstream after 3.1.6, dfm/emcee pull request 531); the jump then
    scales with |x - z| and is not reversible, so that version does not leave the posterior invariant.

    **Arguments:** ``gammas``: the jump scale gamma; further keywords go to :class:`emcee.moves.RedBlueMove`.
    """

    def __init__(self, gammas: float = 1.7, **kwargs):
        self.gammas = float(gammas)
        super().__init__(**kwargs)

    def get_proposal(self, s, c, random):
        c = np.concatenate(c, axis=0)
        ns, ndim = s.shape
        if c.shape[0] < 3:
            raise ValueError("the snooker move needs at least 3 walkers in the complementary half-ensemble")
        pick = np.argsort(random.rand(ns, c.shape[0]), axis=1)[:, :3]  # 3 distinct walkers per proposal
        z, z1, z2 = c[pick[:, 0]], c[pick[:, 1]], c[pick[:, 2]]
        delta = s - z
        r = np.sqrt(np.einsum("ij,ij->i", delta, delta))
        ok = r > 0
        e = delta / np.where(ok, r, 1.0)[:, None]
        q = s + (self.gammas * np.einsum("ij,ij->i", z1 - z2, e))[:, None] * e
        dq = q - z
        r_new = np.sqrt(np.einsum("ij,ij->i", dq, dq))
        with np.errstate(divide="ignore"):
            factor = (ndim - 1.0) * (np.log(r_new) - np.log(np.where(ok, r, 1.0)))
        # x on top of z (probability zero): no move
        return np.where(ok[:, None], q, s), np.where(ok, factor, 0.0)


def emcee_moves(opts: PosteriorOptions) -> list[tuple[emcee.moves.Move, float]]:
    """The emcee move mixture of ``opts.moves``: [(move, weight)], the weights normalised to sum to 1.
    ``de_snooker`` is :class:`SnookerMove` (see there why not emcee's DESnookerMove)."""
    cls = {"stretch": emcee.moves.StretchMove, "de": emcee.moves.DEMove, "de_snooker": SnookerMove}
    total = sum(m.weight for m in opts.moves)
    return [(cls[m.kind](**m.params()), m.weight / total) for m in opts.moves]


def walker_count(opts: PosteriorOptions, ndim: int) -> int:
    """The number of emcee walkers: ``opts.walkers`` or max(32, 2 ndim + 2), rounded up to even.

    Raises :class:`~naraehon_fit.errors.InputError` (key ``posterior.walkers``) when there are fewer than
    2 ndim, or too few for the moves' partners in the other half-ensemble.
    """
    n = opts.walkers if opts.walkers is not None else max(32, 2 * ndim + 2)
    n += n % 2
    if n < 2 * ndim:
        raise InputError(
            f"posterior.walkers={n}: emcee needs at least 2 * ndim = {2 * ndim} walkers for {ndim} parameters",
            key="posterior.walkers",
        )
    need = max(_PARTNERS[m.kind] for m in opts.moves)
    if n // 2 < need:
        raise InputError(
            f"posterior.walkers={n}: the moves {', '.join(sorted({m.kind for m in opts.moves}))} need at least "
            f"{2 * need} walkers (each half-ensemble moves against {need} walker(s) of the other)",
            key="posterior.walkers",
        )
    return n


def split_sizes(nwalkers: int) -> tuple[int, ...]:
    """The numbers of walkers the moves propose at once: the two halves of the ensemble."""
    return tuple(sorted({nwalkers // 2, nwalkers - nwalkers // 2}))
