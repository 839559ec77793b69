"""Compiled loops (numba) behind the NumPy path of the per-frame geometry.

Why: one frame's preprocessing is a few scatters and gathers over ~34k points and ~30k (camera, point)
pairs. In NumPy every step is a separate pass with its temporaries, and the scatter-min (`np.minimum.at`)
and the row gathers of (N, C) arrays are slow paths; together they cost twice the issue's 5 ms budget.
One loop per step does the same arithmetic in float32 (the dtype of a .pcd.bin scan) in one pass.

The torch path (batched, differentiable, on any device) stays in `projection.py`; these kernels compute
the same values and are checked against it and against hand cases in the tests. Each takes plain arrays
(the wrappers in `projection.py`, `preprocess/` prepare dtypes and layouts) and is compiled once per
machine (`cache=True` keeps the machine code in __pycache__).
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

# error_model="numpy": a division by zero gives inf as in NumPy instead of a check per division, which
# would also stop LLVM from vectorising the loops.
_jit = numba.njit(cache=True, nogil=True, error_model="numpy")


@intrinsic
def _prefetch(typingctx, array, row):
    """Ask the CPU to start loading array[row, 0, ...] into the caches (LLVM's prefetch: for reading, kept
    in all cache levels), without waiting for it as a load would."""

    def codegen(context, builder, signature, args):
        array_type = signature.args[0]
        data = context.make_array(array_type)(context, builder, args[0])
        zero = context.get_constant(types.intp, 0)
        ptr = cgutils.get_item_pointer(context, builder, array_type, data, [args[1]] + [zero] * (array_type.ndim - 1),
                                       wraparound=False)
        byte_ptr = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), [byte_ptr, i32, i32, i32]),
                                            "llvm.prefetch.p0i8")
        read, keep_everywhere, data_cache = ir.Constant(i32, 0), ir.Constant(i32, 3), ir.Constant(i32, 1)
        builder.call(fn, [builder.bitcast(ptr, byte_ptr), read, keep_everywhere, data_cache])
        return context.get_dummy_value()

    return types.void(array, row), codegen


@_jit
def rows_outside_box(points, radius):
    """The rows of (N, C) points outside the square |x| < radius and |y| < radius, in order; the input
    itself when every row is outside (the cache path calls this on points it has already filtered)."""
    n, channels = points.shape
    keep = np.empty(n, np.bool_)
    m = 0
    for i in range(n):
        keep[i] = not (abs(points[i, 0]) < radius and abs(points[i, 1]) < radius)
        m += keep[i]
    if m == n:
        return points
    out = np.empty((m, channels), points.dtype)
    j = 0
    for i in range(n):
        if keep[i]:
            for c in range(channels):
                out[j, c] = points[i, c]
            j += 1
    return out


@_jit
def scatter_nearest(pixel, depth_bits, n_pixels):
    """Index of the point with the smallest key in each bin, -1 where empty; ties go to the lower index.

    depth_bits: the float32 bit patterns of the non-negative depths, which order like the depths (NaN last).
    """
    best = np.zeros(n_pixels, np.uint32)
    winner = np.full(n_pixels, -1, np.int64)
    for i in range(pixel.shape[0]):
        p = pixel[i]
        if winner[p] < 0 or depth_bits[i] < best[p]:
            best[p] = depth_bits[i]
            winner[p] = i
    return winner


@_jit
def points_of_winners(winner, n_points):
    """(n_points,) bool: which points won a pixel, from `winner` (each pixel's point index, -1 where empty)."""
    won = np.zeros(n_points, np.bool_)
    for p in range(winner.shape[0]):
        if winner[p] >= 0:
            won[winner[p]] = True
    return won


@_jit
def camera_nearest_centre(camera, point, u, v, depth, needed, n_points, width, height, min_depth):
    """For each of n_points points, the index of its (camera, point) pair whose pixel lies nearest the
    image centre, -1 where it has none deeper than min_depth or is not `needed`.

    The key of a pair is the float32 bit pattern of its squared distance to the centre in image units
    (non-negative float32 bits order like the values) with the low 3 bits replaced by the camera index,
    so each point has one winner and near-ties go to the lower camera (at most 8 cameras).
    """
    m = camera.shape[0]
    centre = np.empty(m, np.float32)
    w, h, half = np.float32(width), np.float32(height), np.float32(0.5)
    for j in range(m):
        du, dv = u[j] / w - half, v[j] / h - half
        centre[j] = du * du + dv * dv
    bits = centre.view(np.uint32)
    none = np.uint32(0xFFFFFFFF)
    best = np.full(n_points, none, np.uint32)
    pair = np.full(n_points, -1, np.int64)
    for j in range(m):
        i = point[j]
        if depth[j] > min_depth and needed[i]:
            key = (bits[j] & np.uint32(0xFFFFFFF8)) | np.uint32(camera[j])
            if key < best[i]:
                best[i], pair[i] = key, j
    return pair


@_jit
def gather_winners(winner, rng, rest, empty):
    """(B, 1 + C, P): the winner's range and its C values of `rest` (B, N, C) in each of the P pixels of
    `winner` (B, P), `empty` where the winner is -1."""
    n_batch, n_pixels = winner.shape
    n_rest = rest.shape[2]
    out = np.empty((n_batch, 1 + n_rest, n_pixels), rng.dtype)
    for b in range(n_batch):
        for p in range(n_pixels):
            w = winner[b, p]
            if w < 0:
                for c in range(1 + n_rest):
                    out[b, c, p] = empty
            else:
                out[b, 0, p] = rng[b, w]
                for c in range(n_rest):
                    out[b, 1 + c, p] = rest[b, w, c]
    return out


@_jit
def project_pairs(proj, x, y, z, width, height, min_depth):
    """(camera, point, u, v, depth) of every (camera, point) pair in front of the camera and inside its image.

    proj: (C, 3, 4) float32 K [R | t]; x, y, z: (N,) float32. Pairs come camera by camera, points in order.
    Per camera, one branch-free (vectorised) pass projects every point, a second keeps the pairs inside.
    The results are views of (C * N) buffers of which only the kept part is ever written (so never paged in).
    """
    n_cams, n = proj.shape[0], x.shape[0]
    camera = np.empty(n_cams * n, np.int64)
    point = np.empty(n_cams * n, np.int64)
    us, vs, zs = np.empty(n_cams * n, np.float32), np.empty(n_cams * n, np.float32), np.empty(n_cams * n, np.float32)
    u_cam, v_cam, z_cam = np.empty(n, np.float32), np.empty(n, np.float32), np.empty(n, np.float32)
    inside = np.empty(n, np.bool_)
    w, h, zero = np.float32(width), np.float32(height), np.float32(0)
    m = 0
    for c in range(n_cams):
        a0, a1, a2, a3 = proj[c, 0, 0], proj[c, 0, 1], proj[c, 0, 2], proj[c, 0, 3]
        b0, b1, b2, b3 = proj[c, 1, 0], proj[c, 1, 1], proj[c, 1, 2], proj[c, 1, 3]
        c0, c1, c2, c3 = proj[c, 2, 0], proj[c, 2, 1], proj[c, 2, 2], proj[c, 2, 3]
        for i in range(n):
            depth = c0 * x[i] + c1 * y[i] + c2 * z[i] + c3
            u = (a0 * x[i] + a1 * y[i] + a2 * z[i] + a3) / depth
            v = (b0 * x[i] + b1 * y[i] + b2 * z[i] + b3) / depth
            u_cam[i], v_cam[i], z_cam[i] = u, v, depth
            inside[i] = (depth > min_depth) & (u >= zero) & (u < w) & (v >= zero) & (v < h)
        for i in range(n):
            if inside[i]:
                camera[m], point[m], us[m], vs[m], zs[m] = c, i, u_cam[i], v_cam[i], z_cam[i]
                m += 1
    return camera[:m], point[:m], us[:m], vs[:m], zs[:m]


@_jit
def pixel_depth_keys(camera, u, v, depth, height, width, min_depth):
    """uint64 keys of the pairs deeper than min_depth inside an (H, W) grid: the flat pixel index
    camera * H * W + row * W + col in the high word, the depth's float32 bit pattern in the low word (which
    orders like the depth for non-negative values), so that sorting the keys puts each pixel's nearest first."""
    keys = np.empty(camera.shape[0], np.uint64)
    bits = depth.view(np.uint32)
    m = 0
    for j in range(camera.shape[0]):
        col, row = np.int64(np.floor(u[j])), np.int64(np.floor(v[j]))
        if depth[j] > min_depth and col < width and row < height:  # >= 0 already; rounding at the edge
            pixel = (camera[j] * height + row) * width + col
            keys[m] = (np.uint64(pixel) << np.uint64(32)) | np.uint64(bits[j])
            m += 1
    return keys[:m]


@_jit
def _stable_order(bucket, n_buckets, among):
    """The indices `among`, stably ordered by bucket[index] in [0, n_buckets): a counting sort."""
    starts = np.zeros(n_buckets + 1, np.int64)
    for i in among:
        starts[bucket[i] + 1] += 1
    for b in range(n_buckets):
        starts[b + 1] += starts[b]
    out = np.empty_like(among)
    for i in among:
        out[starts[bucket[i]]] = i
        starts[bucket[i]] += 1
    return out


@_jit
def nearest_of_each_pixel(keys, width, n_rows):
    """(pixel, float32 depth) of the nearest key of each pixel among `pixel_depth_keys` keys (flat pixel
    row * width + col in the high word), pixels ascending.

    Linear time: two stable counting sorts, by column and then by row, put each pixel's keys together in
    pixel order, and one pass keeps each pixel's smallest depth. (NumPy's quicksort of a frame's 30k keys
    took 1.4 ms here, a fifth of the frame geometry's budget; a counting sort by row with an insertion sort
    inside each row, 0.6 ms on the scans of random order the benchmark draws.) The row is (pixel + 0.5)
    times 1 / width, truncated: exact (the product is off by under 1e-12, the half pixel keeps it 0.5 /
    width from an integer), where an integer division by a width known only at run time costs ~40 cycles.
    """
    n = keys.shape[0]
    inverse = 1.0 / width
    rows, cols = np.empty(n, np.int64), np.empty(n, np.int64)
    for j in range(n):
        pixel = np.int64(keys[j] >> np.uint64(32))
        rows[j] = np.int64((np.float64(pixel) + 0.5) * inverse)
        cols[j] = pixel - rows[j] * width
    order = _stable_order(rows, n_rows, _stable_order(cols, width, np.arange(n)))
    pixels = np.empty(n, np.int64)
    bits = np.empty(n, np.uint32)
    m = 0
    for j in order:
        pixel = np.int64(keys[j] >> np.uint64(32))
        depth = np.uint32(keys[j] & np.uint64(0xFFFFFFFF))
        if m == 0 or pixels[m - 1] != pixel:
            pixels[m], bits[m] = pixel, depth
            m += 1
        elif depth < bits[m - 1]:  # non-negative float32 bit patterns order like the depths
            bits[m - 1] = depth
    return pixels[:m].copy(), bits[:m].copy().view(np.float32)


@_jit
def _top_left(u, v, width, height):
    """The bilinear sample's top-left pixel (x0, y0) and weights (fx, fy) at continuous coordinates u, v
    (pixel centres at +0.5), edges clamped. The corner stays one pixel inside the far edges so that its
    neighbours exist; at the edge the weight goes to 1 instead (the same value as clamping the neighbour)."""
    x = min(max(u - 0.5, 0.0), width - 1.0)
    y = min(max(v - 0.5, 0.0), height - 1.0)
    x0, y0 = min(int(x), max(width - 2, 0)), min(int(y), max(height - 2, 0))
    return x0, y0, np.float32(x - x0), np.float32(y - y0)


@_jit
def bilinear_into(out, rows, flat, width, height, u, v, base, scale):
    """out[rows[i]] = scale * the bilinear sample i of uint8 images flattened to (images * H * W, C), at
    continuous pixel coordinates u, v (pixel centres at +0.5), edges clamped; base[i] is sample i's image
    offset (image index * H * W). Writing the rows here spares NumPy's slow (N, C) row scatter.

    The samples fall anywhere in six 1600 x 900 images (26 MB, which the JPEG decoding has just pushed out
    of the caches), so each waits on memory: prefetching the two image rows of the sample 16 ahead keeps
    several loads in flight and halves the time (1.9 -> 0.8 ms for 18k samples after decoding here)."""
    channels = flat.shape[1]
    dx = 1 if width > 1 else 0
    dy = width if height > 1 else 0
    n = u.shape[0]
    for i in range(n):
        if i + 16 < n:
            x0, y0, _, _ = _top_left(u[i + 16], v[i + 16], width, height)
            ahead = base[i + 16] + y0 * width + x0
            _prefetch(flat, ahead)
            _prefetch(flat, ahead + dy)
        x0, y0, fx, fy = _top_left(u[i], v[i], width, height)
        top = base[i] + y0 * width + x0
        row = rows[i]
        for c in range(channels):
            a, b = np.float32(flat[top, c]), np.float32(flat[top + dx, c])
            d0, d1 = np.float32(flat[top + dy, c]), np.float32(flat[top + dy + dx, c])
            upper = a + (b - a) * fx
            out[row, c] = (upper + (d0 + (d1 - d0) * fx - upper) * fy) * scale


@_jit
def spherical_coordinates(points, quarter_turns):
    """The first half of `projection.spherical_project` for one (N, >=3) scan in one pass: x and y turned
    by `quarter_turns` quarter turns about z (exactly, as `projection._yaw`), the range, and the sine of
    the pitch (z / range clipped to [-1, 1], z / 1 where the range is 0), all in the points' dtype.

    atan2 and asin then take x, y and the sine, and `spherical_pixels` finishes the pixels.
    The arithmetic is the NumPy path's, operation for operation, so every value is bit for bit the same.
    """
    n = points.shape[0]
    xr, yr = np.empty(n, points.dtype), np.empty(n, points.dtype)
    rng, sine = np.empty(n, points.dtype), np.empty(n, points.dtype)
    one = points.dtype.type(1.0)
    turn = quarter_turns % 4
    for i in range(n):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        if turn == 1:
            x, y = -y, x
        elif turn == 2:
            x, y = -x, -y
        elif turn == 3:
            x, y = y, -x
        r = np.sqrt(x * x + y * y + z * z)
        s = z / (r if r > 0 else one)
        xr[i], yr[i], rng[i], sine[i] = x, y, r, min(max(s, -one), one)
    return xr, yr, rng, sine


@_jit
def approximate_angles(x, y, sine, c):
    """atan2(y, x) and asin(sine) in float64 polynomials, rounded to the inputs' dtype: about 2e-9 rad off,
    in one branch-free (vectorised) pass, where NumPy's float32 functions are scalar libm calls (28 ns a
    point here). c: the 10 coefficients of atan(a) ~ a (c0 + c1 a^2 + ...) on [0, 1]. asin(s) is
    atan2(s, sqrt(1 - s^2)); atan2(0, 0) gives 0."""
    n = x.shape[0]
    atan, pitch = np.empty(n, x.dtype), np.empty(n, x.dtype)
    c0, c1, c2, c3, c4, c5, c6, c7, c8, c9 = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9]
    half_pi = np.pi / 2
    for i in range(n):
        for k in range(2):
            if k == 0:
                yi, xi = np.float64(y[i]), np.float64(x[i])
            else:
                si = np.float64(sine[i])
                yi, xi = si, np.sqrt((1.0 - si) * (1.0 + si))
            ax, ay = abs(xi), abs(yi)
            big = max(ax, ay)
            a = min(ax, ay) / (big if big > 0 else 1.0)
            s = a * a
            high = c5 + s * (c6 + s * (c7 + s * (c8 + s * c9)))
            r = a * (c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * high)))))
            r = half_pi - r if ay > ax else r
            r = np.pi - r if xi < 0 else r
            r = -r if yi < 0 else r
            if k == 0:
                atan[i] = r
            else:
                pitch[i] = r
    return atan, pitch


@_jit
def spherical_pixels(x, y, atan, pitch, rng, valid, height, width, pi, half, fov_down, fov, max_range, slack):
    """The second half of `projection.spherical_project`: the flat pixel row * W + col of each point (col =
    floor(0.5 (-atan / pi + 1) W), row = floor((1 - (pitch + fov_down) / fov) H), clamped) from atan2(y, x)
    and the pitch; H * W for points out of range or not `valid`. With a `slack`, -1 where the pixel could
    change if either angle moved by up to `slack` radians, or where x or y is 0 (the sign of a zero decides
    atan2): the caller redoes those with NumPy's own functions and no slack.

    Rounded float operations are monotonic, so equal pixels at both ends of the slack mean the same pixel
    for any angle in between, such as NumPy's own atan2 and asin when `atan` and `pitch` approximate them
    within it. The constants come in the points' dtype, as NumPy casts Python floats, so that each
    operation rounds as the NumPy path's does.
    """
    one, zero = rng.dtype.type(1.0), rng.dtype.type(0.0)
    w, h = rng.dtype.type(width), rng.dtype.type(height)
    pixel = np.empty(rng.shape[0], np.int64)
    for i in range(rng.shape[0]):
        col_lo = np.floor(half * (-(atan[i] + slack) / pi + one) * w)
        col_hi = np.floor(half * (-(atan[i] - slack) / pi + one) * w)
        row_lo = np.floor((one - (pitch[i] + slack + fov_down) / fov) * h)
        row_hi = np.floor((one - (pitch[i] - slack + fov_down) / fov) * h)
        col = min(max(col_lo, zero), w - one)
        row = min(max(row_lo, zero), h - one)
        sure = (col == min(max(col_hi, zero), w - one)) & (row == min(max(row_hi, zero), h - one))
        sure &= (slack == zero) | ((x[i] != zero) & (y[i] != zero))
        r = rng[i]
        inside = valid[i] & (r > zero) & (r < max_range)
        p = np.int64(row) * width + np.int64(col)
        pixel[i] = height * width if not inside else (p if sure else -1)
    return pixel
