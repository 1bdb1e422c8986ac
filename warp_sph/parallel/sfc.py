"""Space-filling-curve keys of integer cell coordinates: Hilbert (default) and Morton (Z-order).

Both map d integer coordinates of `bits` bits each to one integer of d * bits bits (d * bits <= 62,
so keys and the end of their range fit int64) in which nearby keys are nearby cells. The Hilbert curve is continuous:
consecutive keys are face neighbours, so a contiguous key range is a compact, connected set of cells
on a 2^bits cube, with less surface per volume than Morton ranges (which jump): fewer ghosts per
domain. Keys come from Skilling's transpose algorithm (J. Skilling 2004, "Programming the Hilbert
curve", AIP Conf. Proc. 707, 381), vectorised over points with numpy: O(d * bits) array operations.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CURVES", "hilbert_keys", "max_bits", "morton_keys", "sfc_keys"]

CURVES = ("hilbert", "morton")


def max_bits(dimension: int) -> int:
    """Bits per axis that keep d * bits <= 62: keys and the end of the key range fit int64."""
    return 62 // dimension


def _check(cells: np.ndarray, bits: int) -> np.ndarray:
    c = np.asarray(cells)
    if c.ndim != 2 or c.shape[1] not in (1, 2, 3):
        raise ValueError(f"cell coordinates must have shape (N, d), d in 1, 2, 3; got {c.shape}")
    if not 1 <= bits <= max_bits(c.shape[1]):
        raise ValueError(f"bits = {bits}: must be in 1 ... {max_bits(c.shape[1])} for {c.shape[1]} dimensions")
    if c.size and (c.min() < 0 or c.max() >= (1 << bits)):
        raise ValueError(f"cell coordinates must lie in [0, 2^{bits}); got {c.min()} ... {c.max()}")
    return c.astype(np.uint64)


def _interleave(x: list[np.ndarray], bits: int) -> np.ndarray:
    """Key bit (bits - 1 - q) * d + (d - 1 - i) ... : the most significant bit of axis 0 first."""
    d = len(x)
    key = np.zeros(len(x[0]), dtype=np.uint64)
    one = np.uint64(1)
    for q in range(bits - 1, -1, -1):
        for i in range(d):
            key = (key << one) | ((x[i] >> np.uint64(q)) & one)
    return key


def morton_keys(cells: np.ndarray, bits: int) -> np.ndarray:
    c = _check(cells, bits)
    return _interleave([c[:, i].copy() for i in range(c.shape[1])], bits)


def hilbert_keys(cells: np.ndarray, bits: int) -> np.ndarray:
    c = _check(cells, bits)
    d = c.shape[1]
    x = [c[:, i].copy() for i in range(d)]
    if d == 1:
        return x[0]
    m = np.uint64(1) << np.uint64(bits - 1)
    # Inverse undo (Skilling's AxestoTranspose).
    q = m
    while q > 1:
        p = q - np.uint64(1)
        for i in range(d):
            high = (x[i] & q) != 0
            # Bit set: invert the low bits of x[0]; clear: exchange the low bits of x[0] and x[i].
            t = (x[0] ^ x[i]) & p
            x0_invert = x[0] ^ p
            x0_swap = x[0] ^ t
            xi_swap = x[i] ^ t
            if i == 0:
                x[0] = np.where(high, x0_invert, x[0])
            else:
                x[i] = np.where(high, x[i], xi_swap)
                x[0] = np.where(high, x0_invert, x0_swap)
        q >>= np.uint64(1)
    # Gray encode.
    for i in range(1, d):
        x[i] ^= x[i - 1]
    t = np.zeros_like(x[0])
    q = m
    while q > 1:
        t = np.where((x[d - 1] & q) != 0, t ^ (q - np.uint64(1)), t)
        q >>= np.uint64(1)
    for i in range(d):
        x[i] ^= t
    return _interleave(x, bits)


def sfc_keys(cells: np.ndarray, bits: int, curve: str = "hilbert") -> np.ndarray:
    if curve == "hilbert":
        return hilbert_keys(cells, bits)
    if curve == "morton":
        return morton_keys(cells, bits)
    raise ValueError(f"curve = {curve!r}: must be one of {', '.join(CURVES)}")
