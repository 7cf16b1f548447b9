"""Fixed designs over the 21 A21 channels: the paper's B-design, Plackett-Burman, anchors.

All designs are boolean arrays of shape ``(n, 21)`` in :data:`tactopt.configs.A21_CHANNELS`
order, with labels.

The paper's initial design (Sec. IV-B) ``B1..B10``
--------------------------------------------------
* ``B1..B5`` *intra-finger*: all four channels of one finger (Thumb, Fore, Mid, Ring, Little).
* ``B6..B9`` *cross-finger*: position ``k`` (1 proximal, 2 middle, 3 distal, 4 fingertip)
  across the five fingers.
* ``B10`` = Palm + the five fingertips. Justification: ``Palm`` belongs to no finger and no
  finger position, so in ``B1..B9`` it is always off and its effect would be confounded
  with the intercept (only A21 contains it). Pairing ``B10`` with ``B9`` (fingertips only)
  makes the palm's effect a direct contrast ``S(B10) - S(B9)``; fingertips are the
  commonest commercial layout, so the pair is also a practically meaningful comparison.

Plackett-Burman (PB24)
----------------------
The 24-run two-level orthogonal array (Plackett & Burman 1946), built from the cyclic
generator below plus an all-low row; channels take its first 21 columns (high = present).
Rows 25-48 are the fold-over (complements), which de-aliases main effects from two-factor
interactions.
"""

from __future__ import annotations

import numpy as np

from tactopt.configs import A21_CHANNELS, N_A21

# Plackett & Burman (1946), N = 24 generator row (23 entries)
_PB24_GENERATOR = "+++++-+-++--++--+-+----"


def b_design() -> tuple[list[str], np.ndarray]:
    """The ten initial configurations ``B1..B10`` (see the module docstring)."""
    X = np.zeros((10, N_A21), dtype=bool)
    for f in range(5):  # intra-finger sets
        X[f, 4 * f : 4 * f + 4] = True
    for k in range(4):  # cross-finger sets: position k+1 of every finger
        X[5 + k, [4 * f + k for f in range(5)]] = True
    palm = A21_CHANNELS.index("Palm")
    X[9, [4 * f + 3 for f in range(5)]] = True
    X[9, palm] = True
    return [f"B{i + 1}" for i in range(10)], X


def anchors() -> tuple[list[str], np.ndarray]:
    """``A21`` (all channels) and ``A0`` (none): always measured in stage 1."""
    return ["A21", "A0"], np.array([np.ones(N_A21, bool), np.zeros(N_A21, bool)])


def paper_initial_design() -> tuple[list[str], np.ndarray]:
    """``A21, A0, B1..B10``: the paper's data before active learning (12 configurations)."""
    la, Xa = anchors()
    lb, Xb = b_design()
    return la + lb, np.vstack([Xa, Xb])


def pb24_matrix() -> np.ndarray:
    """The 24 x 23 Plackett-Burman matrix in +-1 coding (columns mutually orthogonal)."""
    g = np.array([1 if c == "+" else -1 for c in _PB24_GENERATOR])
    rows = [np.roll(g, i) for i in range(23)] + [-np.ones(23, dtype=int)]
    return np.array(rows)


def plackett_burman(n: int | None = None, foldover: bool = True) -> np.ndarray:
    """The first ``n`` rows of PB24 on 21 channels (then its fold-over, up to 48 rows)."""
    M = pb24_matrix()[:, :N_A21] > 0
    if foldover:
        M = np.vstack([M, ~M])
    if n is None:
        return M
    if n > len(M):
        raise ValueError(f"a Plackett-Burman design here has at most {len(M)} runs, asked for {n}")
    return M[:n]


def random_design(n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` uniformly random subsets (each channel present with probability 1/2)."""
    return rng.integers(0, 2, (n, N_A21)).astype(bool)
