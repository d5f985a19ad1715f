"""Image error metrics, for tests and benchmarks.

    rmse(a, b, mask=None) -> float
    rel_mse(a, b, mask=None, eps=1e-2) -> float

a, b: (H, W, C) or (H, W) float arrays of the same shape (b is the reference).
mask: optional (H, W) bool, True where pixels count; every channel of a counted pixel counts.
Both metrics average over all counted pixels and channels:
    rmse    = sqrt(mean((a - b)^2))
    rel_mse = mean((a - b)^2 / (b^2 + eps))          (relative MSE, Rousselle et al. 2011 style)
Without a mask they are computed by OpenImageIO's ImageBufAlgo (compare → rms_error;
sub/mul/add/div → computePixelStats); with a mask, by numpy on the selected pixels. Any
non-finite value among the counted pixels makes the result NaN (OpenImageIO would silently skip
it), and an empty mask gives NaN.
"""
from __future__ import annotations

import numpy as np
import OpenImageIO as oiio

ImageBufAlgo = oiio.ImageBufAlgo


def _prepare(a, b, mask):
    a = np.asarray(a, np.float32)
    b = np.asarray(b, np.float32)
    if a.shape != b.shape:
        raise ValueError(f"images differ in shape: {a.shape} vs {b.shape}")
    if a.ndim == 2:
        a, b = a[..., None], b[..., None]
    if a.ndim != 3:
        raise ValueError(f"images must be (H, W) or (H, W, C), got {a.shape}")
    if mask is not None:
        mask = np.asarray(mask, bool)
        if mask.shape != a.shape[:2]:
            raise ValueError(f"mask must be {a.shape[:2]}, got {mask.shape}")
    return a, b, mask


def _buf(x: np.ndarray) -> oiio.ImageBuf:
    return oiio.ImageBuf(np.ascontiguousarray(x))


def _check(buf: oiio.ImageBuf) -> oiio.ImageBuf:
    if buf.has_error:
        raise RuntimeError(f"OpenImageIO: {buf.geterror()}")
    return buf


def rmse(a, b, mask=None) -> float:
    """Root-mean-square error over counted pixels and channels (see the module docstring)."""
    a, b, mask = _prepare(a, b, mask)
    if mask is not None:
        d = (a[mask].astype(np.float64) - b[mask])
        if d.size == 0 or not np.isfinite(d).all():
            return float("nan")
        return float(np.sqrt(np.mean(d * d)))
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        return float("nan")
    result = ImageBufAlgo.compare(_buf(a), _buf(b), 0.0, 0.0)
    return float(result.rms_error)


def rel_mse(a, b, mask=None, eps: float = 1e-2) -> float:
    """mean((a - b)^2 / (b^2 + eps)) over counted pixels and channels."""
    a, b, mask = _prepare(a, b, mask)
    if not eps > 0:
        raise ValueError(f"eps must be positive, got {eps}")
    if mask is not None:
        a64, b64 = a[mask].astype(np.float64), b[mask].astype(np.float64)
        if a64.size == 0 or not (np.isfinite(a64).all() and np.isfinite(b64).all()):
            return float("nan")
        return float(np.mean((a64 - b64) ** 2 / (b64 * b64 + eps)))
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        return float("nan")
    A, B = _buf(a), _buf(b)
    d = _check(ImageBufAlgo.sub(A, B))
    num = _check(ImageBufAlgo.mul(d, d))
    den = _check(ImageBufAlgo.add(_check(ImageBufAlgo.mul(B, B)), float(eps)))
    q = _check(ImageBufAlgo.div(num, den))
    stats = ImageBufAlgo.computePixelStats(q)
    return float(np.mean(stats.avg))              # every channel has the same pixel count
