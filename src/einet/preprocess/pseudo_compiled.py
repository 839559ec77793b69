"""Compiled loops (numba) behind the pseudo-depth transform's CPU inference path (`pseudo.py`).

Why: at 6 x 352 x 640 depths, torch makes some twenty-five passes over 1.35M-element planes, runs SLEEF's
atan2 and asin and an int64 scatter: 14-18 ms on two cores, against the issue's 15 ms. Here, camera by
camera (whose 0.9 MB of ranges stay in the caches), each row is one branch-free (vectorised) pass and one
scatter-min into the image, single-threaded: about 10 ms here.

The image must stay bit for bit that of the differentiable torch path, which training sees:
- x, y, z and the squared range follow torch's operations, and its addcmul is one fused multiply-add on
  the CPU (measured), so these kernels call LLVM's fma;
- the square root is left to torch (`torch.sqrt_` on the squared ranges): its CPU sqrt is MKL's, which is
  not correctly rounded, so no other square root gives its bits;
- atan2 and asin are float32 polynomials, and a point's pixel is taken only when it is the same at both
  ends of a slack well above the polynomials' error plus torch's (rounded float operations are monotonic,
  so torch's angle, inside the slack, lands in the same pixel). The other ~0.1 % of the points, and those
  with x or y = 0 (whose signed zeros decide atan2) or a NaN, go back to the caller, which projects them
  with torch's own functions.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

from ..geometry.compiled import _jit  # the geometry kernels' settings (cached, no per-division checks)


@intrinsic
def _fma(typingctx, a, b, c):
    """float32 a * b + c rounded once (LLVM's fma: one instruction where the CPU has FMA)."""

    def codegen(context, builder, signature, args):
        f32 = ir.FloatType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(f32, [f32, f32, f32]), "llvm.fma.f32")
        return builder.call(fn, args)

    return types.float32(types.float32, types.float32, types.float32), codegen


@_jit
def _odd(a, c):
    """a (c0 + c1 a^2 + ... + c7 a^14), float32 (`projection.fit_odd_function`'s form)."""
    s = a * a
    return a * (c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * (c[5] + s * (c[6] + s * c[7])))))))


@_jit
def _atan2(y, x, c):
    ax, ay = abs(x), abs(y)
    big = max(ax, ay)
    r = _odd(min(ax, ay) / (big if big > 0 else np.float32(1)), c)
    r = np.float32(np.pi / 2) - r if ay > ax else r
    r = np.float32(np.pi) - r if x < 0 else r
    return -r if y < 0 else r


@_jit
def _asin(s, c, limit):
    """asin on [-limit, limit]; +-pi/2 beyond, which the caller allows only when its field of view lies
    inside +-asin(limit) (there both land in the clamped first or last row)."""
    r = _odd(s, c)
    r = np.float32(np.pi / 2) if s > limit else r
    return np.float32(-np.pi / 2) if s < -limit else r


@_jit
def squared_ranges(depth, col_term, row_term, t):
    """(H, W) x^2 + y^2 + z^2 of one camera's points t + depth * ray, ray = col_term[:, u] + row_term[:, v], in
    `pseudo._project`'s operations: torch.addcmul is fma(depth, ray, t), then fma(z, z, fma(y, y, x x))."""
    h, w = depth.shape
    out = np.empty((h, w), np.float32)
    for v in range(h):
        r0, r1, r2 = row_term[0, v], row_term[1, v], row_term[2, v]
        for u in range(w):
            d = depth[v, u]
            x = _fma(d, col_term[0, u] + r0, t[0])
            y = _fma(d, col_term[1, u] + r1, t[1])
            z = _fma(d, col_term[2, u] + r2, t[2])
            out[v, u] = _fma(z, z, _fma(y, y, x * x))
    return out


@_jit
def _row_pixels(depth, ranges, valid, c0, c1, c2, r0, r1, r2, t0, t1, t2, k, atan_c, asin_c, width, height,
                trash, pixel):
    """One camera row: each point's flat pixel, `trash` where dropped, -1 where unsure.
    int32 pixels: AVX2 has no vector conversion of floats to int64, and LLVM would not vectorise.

    k: float32 [col scale, col offset, row scale, row offset, max range, tiny, atan slack, asin slack,
    asin limit]; col = floor(atan2(y, x) k0 + k1), row = floor(asin(z / range) k2 + k3), as `_project`.
    """
    one, zero = np.float32(1), np.float32(0)
    last_col, last_row = np.float32(width - 1), np.float32(height - 1)
    # Locals, not k[i] in the loop: LLVM cannot tell that the stores below leave k alone, and would not
    # vectorise.
    col_scale, col_offset, row_scale, row_offset, max_range, tiny = k[0], k[1], k[2], k[3], k[4], k[5]
    atan_slack, asin_slack, asin_limit = k[6], k[7], k[8]
    for u in range(depth.shape[0]):
        d = depth[u]
        x = _fma(d, c0[u] + r0, t0)
        y = _fma(d, c1[u] + r1, t1)
        z = _fma(d, c2[u] + r2, t2)
        rng = ranges[u]
        a = _atan2(y, x, atan_c)
        p = _asin(min(max(z / max(rng, tiny), -one), one), asin_c, asin_limit)
        # The scales are negative: the upper end of each angle gives the lower pixel.
        col = min(max(np.floor((a + atan_slack) * col_scale + col_offset), zero), last_col)
        col_hi = min(max(np.floor((a - atan_slack) * col_scale + col_offset), zero), last_col)
        row = min(max(np.floor((p + asin_slack) * row_scale + row_offset), zero), last_row)
        row_hi = min(max(np.floor((p - asin_slack) * row_scale + row_offset), zero), last_row)
        sure = (col == col_hi) & (row == row_hi) & (x != zero) & (y != zero)  # false for NaN too
        keep = ~((rng >= max_range) | (rng <= zero)) & valid[u]  # as `_project`'s drop, NaN kept
        here = np.int32(row * np.float32(width) + col) if sure else np.int32(-1)
        pixel[u] = here if keep else trash


@_jit
def scatter_nearest_ranges(depth, ranges, valid, col_term, row_term, t, k, atan_c, asin_c, width, height,
                           best, offset, trash):
    """Scatter-min of the float32 ranges' bit patterns (non-negative floats order like them) of one camera's
    (H, W) points into `best` at offset + pixel; returns the flat indices (into H x W) of the points left to
    the caller (see the module docstring). `trash` is `best`'s extra bin for dropped points."""
    h, w = depth.shape
    bits = ranges.view(np.int32)
    pixel = np.empty(w, np.int32)
    left = np.empty(h * w, np.int64)  # only the first ~0.1 % is written (and paged in)
    m = 0
    for v in range(h):
        _row_pixels(depth[v], ranges[v], valid[v], col_term[0], col_term[1], col_term[2], row_term[0, v],
                    row_term[1, v], row_term[2, v], t[0], t[1], t[2], k, atan_c, asin_c, width, height,
                    np.int32(trash - offset), pixel)
        row_bits = bits[v]
        for u in range(w):
            p = pixel[u]
            if p >= 0:
                best[offset + p] = min(best[offset + p], row_bits[u])
            else:
                left[m] = v * w + u
                m += 1
    return left[:m]
