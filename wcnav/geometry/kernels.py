"""The compiled kernels of the 2-D map: ray cast, exact cone, cone parts, clearance.

The map is two arrays: oriented rectangles (walls and boxes) and circles (cylinders). The
kernels read many poses x many sensors in one compiled call — 1000 particles x the sonars is
the workload of the particle filter's update (paper eq. 18, y_m^j(x^i)) — and cap every range at
the sensor's maximum. A ray or cone that starts inside an obstacle reads 0.

The exact cone (docs/sensors.md): a sensor reads the distance to the nearest obstacle point
inside its planar sector (apex at the sensor, half-angle alpha < 90 deg). For one convex shape,
the nearest point of shape n sector is the shape's nearest point when that lies in the sector;
otherwise it lies on the sector's boundary, i.e. it is the nearer of the two edge rays' first
hits (the arc is at the maximum range). No rays inside the cone are needed.
"""
from __future__ import annotations

import math

import numba
import numpy as np

RECT_COLS = 7   # cx, cy, hx, hy, cos(yaw), sin(yaw), yaw


@numba.njit(cache=True, inline="always")
def _slab(lo, ld, h, tmin, tmax):
    """Clip [tmin, tmax] by the slab |lo + t ld| <= h; empty when tmin > tmax (the reference of
    :func:`_ray_rect_local`'s slabs, tests/test_agent_kernels.py)."""
    if ld != 0.0:
        t1 = (-h - lo) / ld
        t2 = (h - lo) / ld
        if t1 > t2:
            t1, t2 = t2, t1
        return max(tmin, t1), min(tmax, t2)
    if lo < -h or lo > h:
        return 1.0, -1.0
    return tmin, tmax


@numba.njit(cache=True, inline="always")
def _receding(lo, ld, h):
    """Outside the slab |lo + t ld| <= h and not moving into it: the ray misses, whatever the
    other slab says (decided without the slab's divisions)."""
    return (lo > h and ld >= 0.0) or (lo < -h and ld <= 0.0)


@numba.njit(cache=True, inline="always")
def _ray_rect_local(lx, ly, ldx, ldy, hx, hy, best):
    """Ray from (lx, ly) along (ldx, ldy) in the rectangle's frame (slab method; the interval
    is the same whichever slab clips first)."""
    if _receding(ly, ldy, hy) or _receding(lx, ldx, hx):
        return best
    # :func:`_slab` of y, then of x, each slab's entry computed first: an entry beyond ``best`` is
    # a hit that cannot count (the hit is at or after it), so the exit's division is not done.
    # Entry and exit are _slab's t1, t2 after its swap (for ld > 0, t1 <= t2: rounding keeps order).
    if ldy != 0.0:
        tmin = max(-np.inf, ((-hy - ly) if ldy > 0.0 else (hy - ly)) / ldy)
        if tmin > best:
            return best
        tmax = min(np.inf, ((hy - ly) if ldy > 0.0 else (-hy - ly)) / ldy)
    elif ly < -hy or ly > hy:
        return best
    else:
        tmin, tmax = -np.inf, np.inf
    if tmin > tmax:
        return best
    if ldx != 0.0:
        tmin = max(tmin, ((-hx - lx) if ldx > 0.0 else (hx - lx)) / ldx)
        if tmin > best:
            return best
        tmax = min(tmax, ((hx - lx) if ldx > 0.0 else (-hx - lx)) / ldx)
    elif lx < -hx or lx > hx:
        return best
    if tmax < tmin or tmax < 0.0:
        return best
    t = tmin if tmin > 0.0 else 0.0          # origin inside: range 0
    return t if t < best else best


@numba.njit(cache=True, inline="always")
def _ray_circle(fx, fy, dx, dy, r, best):
    """Ray from (fx, fy) relative to the circle's centre along the unit (dx, dy)."""
    cc = fx * fx + fy * fy - r * r
    if cc <= 0.0:
        return 0.0
    b = fx * dx + fy * dy
    if b >= 0.0:
        return best
    disc = b * b - cc
    if disc < 0.0:
        return best
    # numerically stable smaller root of t^2 + 2bt + cc = 0
    t = cc / (-b + math.sqrt(disc))
    return t if t < best else best


@numba.njit(cache=True, inline="always")
def _cast_row(i, px, py, pth, ox, oy, ca, sa, first, rects, circles, max_range, out):
    """All rays of pose i. Rays are grouped by origin: rays first[g]..first[g+1]-1 start at
    (ox, oy)[first[g]]; per origin, each shape is moved into its own frame once for all its rays."""
    n_rays = ox.shape[0]
    c = math.cos(pth[i])
    s = math.sin(pth[i])
    for j in range(n_rays):
        out[i, j] = max_range
    reach = max_range * (1.0 + 1e-9) + 1e-9     # beyond this from the origin no hit can count
    for g in range(first.shape[0] - 1):
        j0, j1 = first[g], first[g + 1]
        x0 = px[i] + c * ox[j0] - s * oy[j0]
        y0 = py[i] + s * ox[j0] + c * oy[j0]
        for k in range(rects.shape[0]):
            rc, rs = rects[k, 4], rects[k, 5]
            rx = x0 - rects[k, 0]
            ry = y0 - rects[k, 1]
            lx = rc * rx + rs * ry
            ly = -rs * rx + rc * ry
            ex = max(abs(lx) - rects[k, 2], 0.0)       # origin-to-rectangle distance
            ey = max(abs(ly) - rects[k, 3], 0.0)
            if ex * ex + ey * ey > reach * reach:
                continue
            for j in range(j0, j1):
                dx = c * ca[j] - s * sa[j]          # cos(theta + angle), by the addition formula
                dy = s * ca[j] + c * sa[j]
                out[i, j] = _ray_rect_local(lx, ly, rc * dx + rs * dy, -rs * dx + rc * dy,
                                            rects[k, 2], rects[k, 3], out[i, j])
        for k in range(circles.shape[0]):
            fx = x0 - circles[k, 0]
            fy = y0 - circles[k, 1]
            if fx * fx + fy * fy > (circles[k, 2] + reach) ** 2:
                continue
            for j in range(j0, j1):
                dx = c * ca[j] - s * sa[j]
                dy = s * ca[j] + c * sa[j]
                out[i, j] = _ray_circle(fx, fy, dx, dy, circles[k, 2], out[i, j])


@numba.njit(cache=True)
def cos_sin(ang):
    """The cosines and sines of the angles ``ang``."""
    ca = np.empty(ang.shape[0])
    sa = np.empty(ang.shape[0])
    for j in range(ang.shape[0]):
        ca[j] = math.cos(ang[j])
        sa[j] = math.sin(ang[j])
    return ca, sa


@numba.njit(cache=True)
def cast(px, py, pth, ox, oy, ang, first, rects, circles, max_range, out):
    ca, sa = cos_sin(ang)
    for i in range(px.shape[0]):
        _cast_row(i, px, py, pth, ox, oy, ca, sa, first, rects, circles, max_range, out)


@numba.njit(cache=True, parallel=True)
def cast_parallel(px, py, pth, ox, oy, ang, first, rects, circles, max_range, out):
    """:func:`cast` with the poses split over threads (the same arithmetic per ray)."""
    ca, sa = cos_sin(ang)
    for i in numba.prange(px.shape[0]):
        _cast_row(i, px, py, pth, ox, oy, ca, sa, first, rects, circles, max_range, out)


# Fewer poses than this are cast on one thread: in the closed loop (one 1000-particle update per
# control step) waking the thread pool costs more than it saves (bench/, issue 8 note).
PARALLEL_MIN_POSES = 4096


@numba.njit(cache=True)
def reduce_min(rays, group, n_groups, out):
    for i in range(rays.shape[0]):
        for g in range(n_groups):
            out[i, g] = np.inf
        for j in range(rays.shape[1]):
            g = group[j]
            if rays[i, j] < out[i, g]:
                out[i, g] = rays[i, j]


@numba.njit(cache=True, inline="always")
def _in_sector(vx, vy, ca, sa, tan_half):
    """Does the vector (vx, vy) from the apex lie in the sector of unit axis (ca, sa) and
    half-angle atan(tan_half) (boundary included)?"""
    along = vx * ca + vy * sa
    lat = -vx * sa + vy * ca
    return along > 0.0 and abs(lat) <= along * tan_half


@numba.njit(cache=True, inline="always")
def _cone_one(x0, y0, ca, sa, ch, sh, tan_half, rects, circles, max_range):
    """Exact cone reading from (x0, y0) along the unit axis (ca, sa), half-angle with cosine ch
    and sine sh: per shape, its nearest point if inside the sector, else its first hits along the
    two edge rays (module docstring); the minimum over shapes, capped at ``max_range``."""
    cl, sl = ca * ch - sa * sh, sa * ch + ca * sh          # edge at +alpha
    cr, sr = ca * ch + sa * sh, sa * ch - ca * sh          # edge at -alpha
    best = max_range
    for k in range(rects.shape[0]):
        rc, rs = rects[k, 4], rects[k, 5]
        hx, hy = rects[k, 2], rects[k, 3]
        rx = x0 - rects[k, 0]
        ry = y0 - rects[k, 1]
        lx = rc * rx + rs * ry
        ly = -rs * rx + rc * ry
        ex = min(max(lx, -hx), hx) - lx                    # origin -> nearest point, rectangle frame
        ey = min(max(ly, -hy), hy) - ly
        d2 = ex * ex + ey * ey
        if d2 == 0.0:
            return 0.0                                     # origin inside (or on) the rectangle
        if d2 >= best * best:
            continue
        if _in_sector(rc * ex - rs * ey, rs * ex + rc * ey, ca, sa, tan_half):
            best = math.sqrt(d2)
        else:
            best = _ray_rect_local(lx, ly, rc * cl + rs * sl, -rs * cl + rc * sl, hx, hy, best)
            best = _ray_rect_local(lx, ly, rc * cr + rs * sr, -rs * cr + rc * sr, hx, hy, best)
    for k in range(circles.shape[0]):
        fx = x0 - circles[k, 0]
        fy = y0 - circles[k, 1]
        r = circles[k, 2]
        dc = math.sqrt(fx * fx + fy * fy)
        if dc <= r:
            return 0.0
        if dc - r >= best:
            continue
        if _in_sector(-fx, -fy, ca, sa, tan_half):
            best = dc - r
        else:
            best = _ray_circle(fx, fy, cl, sl, r, best)
            best = _ray_circle(fx, fy, cr, sr, r, best)
    return best


@numba.njit(cache=True, inline="always")
def _cone_row(i, px, py, pth, sx, sy, cb, sb, ch, sh, tan_half, rects, circles, max_range, out):
    c = math.cos(pth[i])
    s = math.sin(pth[i])
    for j in range(sx.shape[0]):
        x0 = px[i] + c * sx[j] - s * sy[j]
        y0 = py[i] + s * sx[j] + c * sy[j]
        ca = c * cb[j] - s * sb[j]                         # cos(theta + bearing)
        sa = s * cb[j] + c * sb[j]
        out[i, j] = _cone_one(x0, y0, ca, sa, ch, sh, tan_half, rects, circles, max_range)


@numba.njit(cache=True)
def cone(px, py, pth, sx, sy, bearing, half, rects, circles, max_range, out):
    cb, sb = cos_sin(bearing)
    ch, sh, tan_half = math.cos(half), math.sin(half), math.tan(half)
    for i in range(px.shape[0]):
        _cone_row(i, px, py, pth, sx, sy, cb, sb, ch, sh, tan_half, rects, circles, max_range, out)


CULL_MARGIN = 1e-6     # m: a culled shape is this much beyond what any reading of the cloud can see


@numba.njit(cache=True)
def _visible(px, py, c, s, sxj, syj, cbj, sbj, half, rects, circles, max_range):
    """Which shapes one sensor can read from any pose of a cloud (a conservative superset; masks of
    the rectangles and of the circles): a shape is left out when it is beyond the maximum range of
    every sensor origin of the cloud (its distance from the origins' centroid, less their spread
    radius), or behind every
    cone (all its points behind the plane, at the origins' spread radius behind their centroid,
    perpendicular to the cloud's mean axis, when every cone's edge is within 90 deg of that axis),
    each by ``CULL_MARGIN``. Such a shape is one :func:`_cone_one` leaves out too: every
    comparison that would skip it holds by far more than rounding."""
    n = px.shape[0]
    ox = np.empty(n)
    oy = np.empty(n)
    gx = gy = 0.0
    ac = as_ = 0.0
    for i in range(n):
        ox[i] = px[i] + c[i] * sxj - s[i] * syj
        oy[i] = py[i] + s[i] * sxj + c[i] * syj
        gx += ox[i]
        gy += oy[i]
        ac += c[i] * cbj - s[i] * sbj                     # the axes' mean direction
        as_ += s[i] * cbj + c[i] * sbj
    gx /= n
    gy /= n
    rho2 = 0.0
    for i in range(n):
        rho2 = max(rho2, (ox[i] - gx) ** 2 + (oy[i] - gy) ** 2)
    rho = math.sqrt(rho2) * (1.0 + 1e-9) + CULL_MARGIN
    norm = math.hypot(ac, as_)
    behind = norm > 0.0 and half < 0.5 * math.pi - 1e-6
    if behind:
        ac /= norm
        as_ /= norm
        least = 1.0                                       # the least cosine of an axis to the mean axis
        for i in range(n):
            least = min(least, (c[i] * cbj - s[i] * sbj) * ac + (s[i] * cbj + c[i] * sbj) * as_)
        behind = least > math.sin(half + 1e-6)            # every axis within 90 deg - half - 1e-6 of it
    reach = max_range + rho + CULL_MARGIN
    keep_r = np.zeros(rects.shape[0], np.bool_)
    for k in range(rects.shape[0]):
        rc, rs, hx, hy = rects[k, 4], rects[k, 5], rects[k, 2], rects[k, 3]
        rx, ry = gx - rects[k, 0], gy - rects[k, 1]
        ex = max(abs(rc * rx + rs * ry) - hx, 0.0)
        ey = max(abs(-rs * rx + rc * ry) - hy, 0.0)
        if ex * ex + ey * ey > reach * reach:
            continue
        if behind:
            front = ((rects[k, 0] - gx) * ac + (rects[k, 1] - gy) * as_ + hx * abs(rc * ac + rs * as_)
                     + hy * abs(-rs * ac + rc * as_))          # the farthest vertex along the axis
            if front < -rho - CULL_MARGIN:
                continue
        keep_r[k] = True
    keep_c = np.zeros(circles.shape[0], np.bool_)
    for k in range(circles.shape[0]):
        dx, dy, r = circles[k, 0] - gx, circles[k, 1] - gy, circles[k, 2]
        if math.hypot(dx, dy) - r > reach:
            continue
        if behind and dx * ac + dy * as_ + r < -rho - CULL_MARGIN:
            continue
        keep_c[k] = True
    return keep_r, keep_c


@numba.njit(cache=True)
def _visible_shapes(px, py, c, s, sxj, syj, cbj, sbj, half, rects, circles, max_range):
    """The shapes of :func:`_visible`, in map order."""
    keep_r, keep_c = _visible(px, py, c, s, sxj, syj, cbj, sbj, half, rects, circles, max_range)
    return rects[keep_r], circles[keep_c]


@numba.njit(cache=True)
def cone_culled(px, py, pth, sx, sy, bearing, half, rects, circles, max_range, out):
    """:func:`cone` for a cloud of poses (the particle filter's): per sensor, only the shapes
    it can read from some pose of the cloud (:func:`_visible_shapes`), each shape for every pose
    in turn (:func:`cone_culled_cs`)."""
    c, s = cos_sin(pth)
    cone_culled_cs(px, py, c, s, sx, sy, bearing, half, rects, circles, max_range, out)


@numba.njit(cache=True, inline="always")
def _slab_span(lo, ld, h):
    """The entry and exit t of the slab |lo + t ld| <= h, without a branch (the same values as
    :func:`_ray_rect_local`'s: for ld != 0 the smaller and larger of its two quotients; for ld = 0
    the whole line inside, else empty). The quotients by 0 are computed and discarded: the caller
    compiles with numpy's error model."""
    t1 = (-h - lo) / ld
    t2 = (h - lo) / ld
    inside = lo >= -h and lo <= h
    if ld == 0.0:
        return (-np.inf, np.inf) if inside else (np.inf, -np.inf)
    return min(t1, t2), max(t1, t2)


@numba.njit(cache=True, inline="always")
def _rect_first_hit(lx, ly, ldx, ldy, hx, hy):
    """:func:`_ray_rect_local`'s first hit without ``best`` (inf: none), as selects, not early returns."""
    yin, yout = _slab_span(ly, ldy, hy)
    xin, xout = _slab_span(lx, ldx, hx)
    tmin, tmax = max(yin, xin), min(yout, xout)
    t = tmin if tmin > 0.0 else 0.0                        # origin inside: range 0
    return t if tmax >= tmin and tmax >= 0.0 else np.inf


@numba.njit(cache=True, inline="always")
def _circle_first_hit(fx, fy, dx, dy, r):
    """:func:`_ray_circle`'s first hit without ``best`` (inf: none), as selects, not early returns."""
    cc = fx * fx + fy * fy - r * r
    b = fx * dx + fy * dy
    disc = b * b - cc
    t = cc / (-b + math.sqrt(max(disc, 0.0)))
    if cc <= 0.0:
        return 0.0
    return t if b < 0.0 and disc >= 0.0 else np.inf


@numba.njit(cache=True, error_model="numpy")
def cone_culled_cs(px, py, c, s, sx, sy, bearing, half, rects, circles, max_range, out):
    """:func:`cone_culled` given the headings' cosines ``c`` and sines ``s`` (the particle filter
    keeps them: its motion model, cast, estimate and covariance share one ``cos``/``sin`` a pose).

    Shape by shape (issue 27, round 8): per sensor, each kept shape's reading from every pose in
    one loop without branches (LLVM vectorizes it; a branch a shape was one misprediction in a few),
    the reading the least of them, capped. A shape's reading is :func:`_cone_one`'s — 0 from inside,
    the nearest point's distance when in the sector, else the nearer edge ray's first hit — but
    every part is computed and the rest discarded, and no shape is skipped for being farther than
    the reading so far. So the reading is the least over shapes whatever their order or cull;
    :func:`cone`'s can differ from it only where its skip of a shape (its nearest point's squared
    distance against the squared reading so far) and the shape's own reading fall within rounding
    of each other (tests/test_agent_kernels.py)."""
    cb, sb = cos_sin(bearing)
    ch, sh, tan_half = math.cos(half), math.sin(half), math.tan(half)
    n = px.shape[0]
    x0, y0, ca, sa = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    cl, sl, cr, sr = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    best = np.empty(n)
    for j in range(sx.shape[0]):
        r_j, c_j = _visible_shapes(px, py, c, s, sx[j], sy[j], cb[j], sb[j], half, rects, circles, max_range)
        for i in range(n):
            x0[i] = px[i] + c[i] * sx[j] - s[i] * sy[j]
            y0[i] = py[i] + s[i] * sx[j] + c[i] * sy[j]
            ca[i] = c[i] * cb[j] - s[i] * sb[j]                # cos(theta + bearing)
            sa[i] = s[i] * cb[j] + c[i] * sb[j]
            cl[i], sl[i] = ca[i] * ch - sa[i] * sh, sa[i] * ch + ca[i] * sh      # edge at +alpha
            cr[i], sr[i] = ca[i] * ch + sa[i] * sh, sa[i] * ch - ca[i] * sh      # edge at -alpha
            best[i] = max_range
        for k in range(r_j.shape[0]):
            qx, qy, hx, hy, rc, rs = r_j[k, 0], r_j[k, 1], r_j[k, 2], r_j[k, 3], r_j[k, 4], r_j[k, 5]
            for i in range(n):
                rx = x0[i] - qx
                ry = y0[i] - qy
                lx = rc * rx + rs * ry
                ly = -rs * rx + rc * ry
                ex = min(max(lx, -hx), hx) - lx                # origin -> nearest point, rectangle frame
                ey = min(max(ly, -hy), hy) - ly
                d2 = ex * ex + ey * ey
                tl = _rect_first_hit(lx, ly, rc * cl[i] + rs * sl[i], -rs * cl[i] + rc * sl[i], hx, hy)
                tr = _rect_first_hit(lx, ly, rc * cr[i] + rs * sr[i], -rs * cr[i] + rc * sr[i], hx, hy)
                if d2 == 0.0:
                    v = 0.0                                    # origin inside (or on) the rectangle
                elif _in_sector(rc * ex - rs * ey, rs * ex + rc * ey, ca[i], sa[i], tan_half):
                    v = math.sqrt(d2)
                else:
                    v = min(tl, tr)
                best[i] = v if v < best[i] else best[i]
        for k in range(c_j.shape[0]):
            qx, qy, r = c_j[k, 0], c_j[k, 1], c_j[k, 2]
            for i in range(n):
                fx = x0[i] - qx
                fy = y0[i] - qy
                dc = math.sqrt(fx * fx + fy * fy)
                tl = _circle_first_hit(fx, fy, cl[i], sl[i], r)
                tr = _circle_first_hit(fx, fy, cr[i], sr[i], r)
                if dc <= r:
                    v = 0.0
                elif _in_sector(-fx, -fy, ca[i], sa[i], tan_half):
                    v = dc - r
                else:
                    v = min(tl, tr)
                best[i] = v if v < best[i] else best[i]
        for i in range(n):
            out[i, j] = best[i]


CULL_MIN_POSES = 32    # fewer poses: the plain loop (culling costs a pass over the cloud per sensor)


@numba.njit(cache=True, parallel=True)
def cone_parallel(px, py, pth, sx, sy, bearing, half, rects, circles, max_range, out):
    """:func:`cone` with the poses split over threads (the same arithmetic per reading)."""
    cb, sb = cos_sin(bearing)
    ch, sh, tan_half = math.cos(half), math.sin(half), math.tan(half)
    for i in numba.prange(px.shape[0]):
        _cone_row(i, px, py, pth, sx, sy, cb, sb, ch, sh, tan_half, rects, circles, max_range, out)


@numba.njit(cache=True, inline="always")
def _rect_hit(lx, ly, ldx, ldy, hx, hy, rc, rs):
    """A ray's entry into a rectangle by the slab test, the ray (lx, ly) + t (ldx, ldy) in the
    rectangle's frame (half sizes hx, hy; its rotation cos rc, sin rs): (t, nx, ny), the entry's
    outward face normal in the world frame; t = 0 from inside, inf when missed."""
    t_in, t_out, nlx, nly = -np.inf, np.inf, 0.0, 0.0
    for axis in range(2):
        lo, ld, h = (lx, ldx, hx) if axis == 0 else (ly, ldy, hy)
        if ld == 0.0:
            if lo < -h or lo > h:
                return np.inf, 0.0, 0.0
            continue
        t1, t2 = (-h - lo) / ld, (h - lo) / ld
        if t1 > t2:
            t1, t2 = t2, t1
        if t1 > t_in:
            t_in = t1
            nlx, nly = (-math.copysign(1.0, ld), 0.0) if axis == 0 else (0.0, -math.copysign(1.0, ld))
        t_out = min(t_out, t2)
    if t_in > t_out or t_out < 0.0:
        return np.inf, 0.0, 0.0
    return max(t_in, 0.0), rc * nlx - rs * nly, rs * nlx + rc * nly


@numba.njit(cache=True)
def _ray_hit(x0, y0, dx, dy, rects, circles, max_range, skip):
    """First hit of the unit ray (dx, dy) from (x0, y0) within ``max_range``, shape ``skip``
    excluded (rectangles first, then circles): (t, shape, nx, ny), the outward unit normal at the
    hit; (inf, -1, 0, 0) when nothing is hit. An origin inside a shape hits it at t = 0."""
    best, shape, bnx, bny = np.inf, -1, 0.0, 0.0
    for k in range(rects.shape[0]):
        if k == skip:
            continue
        rc, rs = rects[k, 4], rects[k, 5]
        hx, hy = rects[k, 2], rects[k, 3]
        rx, ry = x0 - rects[k, 0], y0 - rects[k, 1]
        lx, ly = rc * rx + rs * ry, -rs * rx + rc * ry
        ldx, ldy = rc * dx + rs * dy, -rs * dx + rc * dy
        t, nx, ny = _rect_hit(lx, ly, ldx, ldy, hx, hy, rc, rs)
        if t < best and t <= max_range:
            best, shape, bnx, bny = t, k, nx, ny
    n_r = rects.shape[0]
    for k in range(circles.shape[0]):
        if n_r + k == skip:
            continue
        fx, fy, r = x0 - circles[k, 0], y0 - circles[k, 1], circles[k, 2]
        t = _ray_circle(fx, fy, dx, dy, r, np.inf)
        if t < best and t <= max_range:
            best, shape = t, n_r + k
            bnx, bny = (fx + t * dx) / r, (fy + t * dy) / r
    return best, shape, bnx, bny


# columns of the per-edge-ray record of cone_view
EDGE_T, EDGE_SHAPE, EDGE_INCIDENCE, EDGE_X, EDGE_Y, EDGE_T2, EDGE_COLS = 0, 1, 2, 3, 4, 5, 6


@numba.njit(cache=True, inline="always")
def _rect_offset(x0, y0, rects, k):
    """(rc, rs, ex, ey): rectangle k's rotation and the offset from (x0, y0) to its nearest point,
    in the rectangle's frame ((0, 0) from inside)."""
    rc, rs = rects[k, 4], rects[k, 5]
    rx, ry = x0 - rects[k, 0], y0 - rects[k, 1]
    lx, ly = rc * rx + rs * ry, -rs * rx + rc * ry
    return rc, rs, min(max(lx, -rects[k, 2]), rects[k, 2]) - lx, min(max(ly, -rects[k, 3]), rects[k, 3]) - ly


@numba.njit(cache=True, inline="always")
def _circle_offset(x0, y0, cx, cy, r):
    """(d, vx, vy): the distance from (x0, y0) to the nearest point of the circle (cx, cy, r) and
    the offset to that point; (0, 0, 0) from inside."""
    fx, fy = cx - x0, cy - y0
    dc = math.sqrt(fx * fx + fy * fy)
    d = max(dc - r, 0.0)
    if dc > 0.0:
        return d, fx * d / dc, fy * d / dc
    return d, 0.0, 0.0


@numba.njit(cache=True)
def cone_view(x, y, th, sx, sy, bearing, half, rects, circles, max_range, near, near_off, near_pt, edge):
    """The parts of every sensor's exact cone at one pose (see :func:`cone_view`)."""
    c, s = math.cos(th), math.sin(th)
    tan_half = math.tan(half)
    n_r = rects.shape[0]
    for j in range(sx.shape[0]):
        x0 = x + c * sx[j] - s * sy[j]
        y0 = y + s * sx[j] + c * sy[j]
        a = th + bearing[j]
        ca, sa = math.cos(a), math.sin(a)
        for k in range(n_r + circles.shape[0]):
            if k < n_r:
                rc, rs, ex, ey = _rect_offset(x0, y0, rects, k)
                vx, vy = rc * ex - rs * ey, rs * ex + rc * ey
                d = math.sqrt(vx * vx + vy * vy)
            else:
                q = k - n_r
                d, vx, vy = _circle_offset(x0, y0, circles[q, 0], circles[q, 1], circles[q, 2])
            near_pt[j, k, 0], near_pt[j, k, 1] = x0 + vx, y0 + vy
            if d == 0.0:
                near[j, k], near_off[j, k] = 0.0, 0.0
            elif d <= max_range and _in_sector(vx, vy, ca, sa, tan_half):
                near[j, k] = d
                near_off[j, k] = math.atan2(-vx * sa + vy * ca, vx * ca + vy * sa)
            else:
                near[j, k], near_off[j, k] = np.inf, np.nan
        for e in range(2):
            ae = a + (half if e == 0 else -half)
            dx, dy = math.cos(ae), math.sin(ae)
            t, shape, nx, ny = _ray_hit(x0, y0, dx, dy, rects, circles, max_range, -1)
            edge[j, e, EDGE_T], edge[j, e, EDGE_SHAPE] = t, shape
            edge[j, e, EDGE_T2] = np.inf
            if shape < 0:
                edge[j, e, EDGE_INCIDENCE], edge[j, e, EDGE_X], edge[j, e, EDGE_Y] = np.nan, np.nan, np.nan
                continue
            cos_inc = min(1.0, max(0.0, -(dx * nx + dy * ny)))
            edge[j, e, EDGE_INCIDENCE] = math.acos(cos_inc) if t > 0.0 else 0.0
            hx, hy = x0 + t * dx, y0 + t * dy
            edge[j, e, EDGE_X], edge[j, e, EDGE_Y] = hx, hy
            if t > 0.0:                                     # second leg of a specular bounce
                k2 = 2.0 * (dx * nx + dy * ny)
                t2, _, _, _ = _ray_hit(hx, hy, dx - k2 * nx, dy - k2 * ny, rects, circles, max_range, shape)
                edge[j, e, EDGE_T2] = t2


@numba.njit(cache=True, inline="always")
def _ray_hit_within(x0, y0, dx, dy, rects, circles, max_range, below, at_most):
    """:func:`_ray_hit` over the shapes whose nearest point is nearer than ``below`` and at most
    ``at_most`` away: where the first hit over all shapes is nearer than ``below`` and at most
    ``at_most``, the same (t, shape, nx, ny) — a hit is never nearer than its shape's nearest
    point, and of equal hits the first shape is nearer than ``below`` too; elsewhere a hit that
    fails one of the two bounds, or none."""
    best, shape, bnx, bny = np.inf, -1, 0.0, 0.0
    lim = min(below, at_most)
    bound2 = lim * lim * (1.0 + 1e-12) if lim < np.inf else np.inf
    for k in range(rects.shape[0]):
        rc, rs = rects[k, 4], rects[k, 5]
        hx, hy = rects[k, 2], rects[k, 3]
        rx, ry = x0 - rects[k, 0], y0 - rects[k, 1]
        lx, ly = rc * rx + rs * ry, -rs * rx + rc * ry
        ex = min(max(lx, -hx), hx) - lx
        ey = min(max(ly, -hy), hy) - ly
        dk2 = ex * ex + ey * ey
        if dk2 >= bound2 or dk2 >= best * best * (1.0 + 1e-12):      # cheap bounds first (sqrt is monotone)
            continue
        dk = math.sqrt(dk2)
        if dk >= below or dk > at_most or dk >= best:
            continue
        ldx, ldy = rc * dx + rs * dy, -rs * dx + rc * dy
        t, nx, ny = _rect_hit(lx, ly, ldx, ldy, hx, hy, rc, rs)
        if t < best and t <= max_range:
            best, shape, bnx, bny = t, k, nx, ny
    n_r = rects.shape[0]
    for k in range(circles.shape[0]):
        fx, fy, r = x0 - circles[k, 0], y0 - circles[k, 1], circles[k, 2]
        dk = max(math.sqrt(fx * fx + fy * fy) - r, 0.0)
        if dk >= below or dk > at_most or dk >= best:
            continue
        t = _ray_circle(fx, fy, dx, dy, r, np.inf)
        if t < best and t <= max_range:
            best, shape = t, n_r + k
            bnx, bny = (fx + t * dx) / r, (fy + t * dy) / r
    return best, shape, bnx, bny


@numba.njit(cache=True, inline="always")
def _echo_one(x0, y0, a, half, tan_half, rects, circles, critical, max_range, edge_range, blind):
    """The noise-free reading of one ultrasonic sensor at (x0, y0), axis angle ``a``
    (docs/sensors.md, rules 1-3): each shape's nearest point in the sector echoes (incidence 0)
    if it lies within the beam pattern's range r_max(theta) = max_range * edge_range^((theta /
    half)^2); each edge ray's first hit echoes if its incidence is at most that shape's
    ``critical`` angle and it lies within r_max(half); the nearest echo, at least ``blind``,
    else ``max_range``. What :func:`cone_view` and the world's UltrasonicSonar.echoes give
    without multipath, crosstalk and noise."""
    ca, sa = math.cos(a), math.sin(a)
    n_r = rects.shape[0]
    best = np.inf
    edge_beam = max_range * edge_range               # r_max at the cone's edge, the least in it
    for k in range(n_r + circles.shape[0]):
        if k < n_r:
            rc, rs, ex, ey = _rect_offset(x0, y0, rects, k)
            d2 = ex * ex + ey * ey
            if d2 > 0.0 and d2 >= best * best * (1.0 + 1e-12):
                continue                                   # farther than an echo already found
            vx, vy = rc * ex - rs * ey, rs * ex + rc * ey
            d = math.sqrt(vx * vx + vy * vy)
        else:
            q = k - n_r
            d, vx, vy = _circle_offset(x0, y0, circles[q, 0], circles[q, 1], circles[q, 2])
        if d == 0.0:
            best = 0.0
            break
        if d < best and d <= max_range and _in_sector(vx, vy, ca, sa, tan_half):
            if d <= edge_beam:
                best = d
                continue
            x = math.atan2(-vx * sa + vy * ca, vx * ca + vy * sa) / half
            if d <= max_range * edge_range ** (x * x):
                best = d
    for e in range(2):
        ae = a + (half if e == 0 else -half)
        dx, dy = math.cos(ae), math.sin(ae)
        t, shape, nx, ny = _ray_hit_within(x0, y0, dx, dy, rects, circles, max_range, best, edge_beam)
        if shape < 0 or t >= best or t > edge_beam:
            continue
        inc = math.acos(min(1.0, max(0.0, -(dx * nx + dy * ny)))) if t > 0.0 else 0.0
        if shape < critical.shape[0] and inc <= critical[shape]:
            best = t
    if best == np.inf:
        return max_range
    return min(max(best, blind), max_range)


@numba.njit(cache=True)
def cone_echo(px, py, pth, sx, sy, bearing, half, rects, circles, critical, max_range, edge_range, blind, out):
    """:func:`_echo_one` of every sensor (chair-frame position (sx, sy), bearing) at every pose."""
    tan_half = math.tan(half)
    for i in range(px.shape[0]):
        c, s = math.cos(pth[i]), math.sin(pth[i])
        for j in range(sx.shape[0]):
            out[i, j] = _echo_one(px[i] + c * sx[j] - s * sy[j], py[i] + s * sx[j] + c * sy[j], pth[i] + bearing[j],
                                  half, tan_half, rects, circles, critical, max_range, edge_range, blind)


@numba.njit(cache=True)
def cone_echo_culled(px, py, pth, sx, sy, bearing, half, rects, circles, critical, max_range, edge_range, blind,
                     out):
    """:func:`cone_echo` for a cloud of poses (the particle filter's): per sensor, only the shapes
    it can echo from some pose of the cloud (:func:`_visible`: a shape beyond the maximum range
    or behind the cone has no nearest point in the sector and no edge-ray hit within range), in
    map order and with their critical angles, through the same :func:`_echo_one` — the same
    readings, bit for bit (tests/test_agent_kernels.py)."""
    c, s = cos_sin(pth)
    cone_echo_culled_cs(px, py, pth, c, s, sx, sy, bearing, half, rects, circles, critical, max_range, edge_range,
                        blind, out)


@numba.njit(cache=True, inline="always")
def _edge_first_hit(x0, y0, dx, dy, rects, circles, max_range, t, shape, nx, ny):
    """:func:`_ray_hit`'s first hit within ``max_range`` of the unit rays (dx, dy) from (x0, y0), one
    a pose, shape by shape (rectangles first, then circles; of equal hits the first shape's), into
    ``t`` (inf: none), ``shape`` (-1), ``nx``, ``ny`` (the outward unit normal at the hit). The
    rectangle's normal is that of the slab entered last (x on a tie, as :func:`_rect_hit`)."""
    n = x0.shape[0]
    for i in range(n):
        t[i], shape[i], nx[i], ny[i] = np.inf, -1, 0.0, 0.0
    for k in range(rects.shape[0]):
        qx, qy, hx, hy, rc, rs = rects[k, 0], rects[k, 1], rects[k, 2], rects[k, 3], rects[k, 4], rects[k, 5]
        for i in range(n):
            rx, ry = x0[i] - qx, y0[i] - qy
            lx, ly = rc * rx + rs * ry, -rs * rx + rc * ry
            ldx, ldy = rc * dx[i] + rs * dy[i], -rs * dx[i] + rc * dy[i]
            yin, yout = _slab_span(ly, ldy, hy)
            xin, xout = _slab_span(lx, ldx, hx)
            tmin, tmax = max(yin, xin), min(yout, xout)
            tk = max(tmin, 0.0) if tmax >= tmin and tmax >= 0.0 else np.inf
            if tk < t[i] and tk <= max_range:
                if yin > xin:
                    nlx, nly = 0.0, -math.copysign(1.0, ldy)
                else:
                    nlx, nly = -math.copysign(1.0, ldx), 0.0
                t[i], shape[i], nx[i], ny[i] = tk, k, rc * nlx - rs * nly, rs * nlx + rc * nly
    n_r = rects.shape[0]
    for k in range(circles.shape[0]):
        qx, qy, r = circles[k, 0], circles[k, 1], circles[k, 2]
        for i in range(n):
            fx, fy = x0[i] - qx, y0[i] - qy
            tk = _circle_first_hit(fx, fy, dx[i], dy[i], r)
            if tk < t[i] and tk <= max_range:
                t[i], shape[i], nx[i], ny[i] = tk, n_r + k, (fx + tk * dx[i]) / r, (fy + tk * dy[i]) / r


@numba.njit(cache=True, inline="always")
def _echo_frames(j, px, py, c, s, sx, sy, cb, sb, ch, sh, half, rects, circles, crit, max_range, x0, y0, ca, sa,
                 dxe, dye, best):
    """Sensor j's part of a cloud's echo cast: its kept shapes (:func:`_visible`) with their
    critical angles, and per pose its origin (x0, y0), unit axis (ca, sa), edge rays (dxe, dye)
    and ``best`` = inf."""
    n_r = rects.shape[0]
    keep_r, keep_c = _visible(px, py, c, s, sx[j], sy[j], cb[j], sb[j], half, rects, circles, max_range)
    crit_j = np.concatenate((crit[:n_r][keep_r], crit[n_r:][keep_c]))
    for i in range(px.shape[0]):
        x0[i] = px[i] + c[i] * sx[j] - s[i] * sy[j]
        y0[i] = py[i] + s[i] * sx[j] + c[i] * sy[j]
        ca[i] = c[i] * cb[j] - s[i] * sb[j]                # cos(theta + bearing)
        sa[i] = s[i] * cb[j] + c[i] * sb[j]
        dxe[0, i], dye[0, i] = ca[i] * ch - sa[i] * sh, sa[i] * ch + ca[i] * sh      # edge at +alpha
        dxe[1, i], dye[1, i] = ca[i] * ch + sa[i] * sh, sa[i] * ch - ca[i] * sh      # edge at -alpha
        best[i] = np.inf
    return rects[keep_r], circles[keep_c], crit_j


@numba.njit(cache=True, inline="always")
def _edge_rays(x0, y0, dxe, dye, rects, circles, max_range, te, she, nxe, nye):
    """Both edge rays' first hits (:func:`_edge_first_hit`; row 0 the +alpha edge, row 1 the -alpha)."""
    for e in range(2):
        _edge_first_hit(x0, y0, dxe[e], dye[e], rects, circles, max_range, te[e], she[e], nxe[e], nye[e])


@numba.njit(cache=True, inline="always")
def _may_echo(t, shape, best, edge_beam):
    """Can an edge ray's first hit at t (shape -1: none) be the echo, nearer than ``best`` and within
    r_max(alpha) (rule 2's range)?"""
    return not (shape < 0 or t >= best or t > edge_beam)


@numba.njit(cache=True, inline="always")
def _critical_padded(critical, n_shapes):
    """Each shape's critical angle; -inf (no edge echo) for a shape without one."""
    crit = np.full(n_shapes, -np.inf)
    m = min(crit.shape[0], critical.shape[0])
    crit[:m] = critical[:m]
    return crit


@numba.njit(cache=True, error_model="numpy")
def cone_echo_culled_cs(px, py, pth, c, s, sx, sy, bearing, half, rects, circles, critical, max_range, edge_range,
                        blind, out):
    """:func:`cone_echo_culled` given the headings' cosines ``c`` and sines ``s`` (as
    :func:`cone_culled_cs`), shape by shape (issue 27, round 8): per sensor, each kept shape's
    nearest-point echo from every pose in one loop, then each edge ray's first hit over the kept
    shapes (:func:`_edge_first_hit`), then :func:`_echo_one`'s rules per pose. The same rules and
    arithmetic as :func:`_echo_one`, whose shape skips (a nearest point beyond the echo so far, by a
    relative 1e-12) leave out only shapes that could not echo nearer; the readings are its own but
    where rounding decides between two shapes' equal distances. The reference of
    :func:`cone_echo_bounded_cs`."""
    ch, sh, tan_half = math.cos(half), math.sin(half), math.tan(half)
    cb, sb = cos_sin(bearing)
    crit = _critical_padded(critical, rects.shape[0] + circles.shape[0])
    n = px.shape[0]
    edge_beam = max_range * edge_range                    # r_max at the cone's edge, the least in it
    x0, y0, ca, sa, best = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    dxe, dye, te, nxe, nye = np.empty((2, n)), np.empty((2, n)), np.empty((2, n)), np.empty((2, n)), np.empty((2, n))
    she = np.empty((2, n), np.int64)
    for j in range(sx.shape[0]):
        r_j, c_j, crit_j = _echo_frames(j, px, py, c, s, sx, sy, cb, sb, ch, sh, half, rects, circles, crit,
                                        max_range, x0, y0, ca, sa, dxe, dye, best)
        for k in range(r_j.shape[0] + c_j.shape[0]):
            for i in range(n):
                if k < r_j.shape[0]:
                    rc, rs, ex, ey = _rect_offset(x0[i], y0[i], r_j, k)
                    vx, vy = rc * ex - rs * ey, rs * ex + rc * ey
                    d = math.sqrt(vx * vx + vy * vy)
                else:
                    q = k - r_j.shape[0]
                    d, vx, vy = _circle_offset(x0[i], y0[i], c_j[q, 0], c_j[q, 1], c_j[q, 2])
                if d == 0.0:
                    best[i] = 0.0
                elif d < best[i] and d <= max_range and _in_sector(vx, vy, ca[i], sa[i], tan_half):
                    if d <= edge_beam:
                        best[i] = d
                    else:
                        x = math.atan2(-vx * sa[i] + vy * ca[i], vx * ca[i] + vy * sa[i]) / half
                        if d <= max_range * edge_range ** (x * x):
                            best[i] = d
        _edge_rays(x0, y0, dxe, dye, r_j, c_j, max_range, te, she, nxe, nye)
        for i in range(n):
            b = best[i]
            for e in range(2):
                t, shape = te[e, i], she[e, i]
                if not _may_echo(t, shape, b, edge_beam):
                    continue
                cos_inc = -(dxe[e, i] * nxe[e, i] + dye[e, i] * nye[e, i])
                inc = math.acos(min(1.0, max(0.0, cos_inc))) if t > 0.0 else 0.0
                if inc <= crit_j[shape]:
                    b = t
            out[i, j] = max_range if b == np.inf else min(max(b, blind), max_range)


BEAM_BINS = 256        # bins of the beam pattern's bounds (:func:`beam_bounds`) over (r_max(alpha), max_range]
BOUND_MARGIN = 1e-9    # relative: what a bound leaves to the exact test (rounding is ~1e-15)


@numba.njit(cache=True)
def _tan2_within(d, max_range, edge_range, half):
    """tan^2 of the off-axis angle theta at which the beam pattern's range max_range *
    edge_range^((theta / half)^2) is d (max_range * edge_range <= d <= max_range)."""
    return math.tan(half * math.sqrt(math.log(d / max_range) / math.log(edge_range))) ** 2


@numba.njit(cache=True)
def beam_bounds(max_range, edge_range, half):
    """Bounds (2, BEAM_BINS) that decide the beam pattern's test d <= r_max(theta) (docs/sensors.md,
    rule 1) without its atan2 and pow for most d: for d in bin b of (r_max(alpha), max_range], a
    point at (lat, along) off and along the axis is inside when lat^2 <= bounds[0, b] along^2 and
    outside when lat^2 >= bounds[1, b] along^2 (tan^2 of the angle where r_max is the bin's far and
    near end, each moved outwards by 1e-3 of a bin and BOUND_MARGIN of max_range); else the exact
    test decides. No bins (shape (2, 0)) where the pattern is degenerate (edge_range not in (0, 1),
    half not in (0, 90 deg)): the exact test always."""
    edge_beam = max_range * edge_range
    if not (0.0 < edge_range < 1.0 and 0.0 < half < 0.5 * math.pi and max_range > 0.0
            and max_range - edge_beam > 1e-6 * max_range and edge_beam > 1e-100 and math.isfinite(max_range)):
        return np.empty((2, 0))
    w = (max_range - edge_beam) / BEAM_BINS
    m = 1e-3 * w + BOUND_MARGIN * max_range
    bounds = np.empty((2, BEAM_BINS))
    for b in range(BEAM_BINS):
        far, near = edge_beam + (b + 1) * w + m, edge_beam + b * w - m
        bounds[0, b] = _tan2_within(far, max_range, edge_range, half) if far < max_range else -1.0
        bounds[1, b] = _tan2_within(near, max_range, edge_range, half) if near > edge_beam else np.inf
    return bounds


@numba.njit(cache=True, inline="always")
def _in_beam(d, vx, vy, ca, sa, half, max_range, edge_range, edge_beam, bounds, per_m):
    """:func:`_echo_one`'s beam test of a nearest point in the sector at distance d and offset (vx,
    vy), for axis (ca, sa): d <= r_max(theta), decided by :func:`beam_bounds` where they decide and
    by the exact atan2 and pow elsewhere (the same answer)."""
    if d <= edge_beam:
        return True
    lat, along = -vx * sa + vy * ca, vx * ca + vy * sa
    nb = bounds.shape[1]
    if nb > 0:
        b = min(max(int((d - edge_beam) * per_m), 0), nb - 1)
        if lat * lat <= bounds[0, b] * (along * along):
            return True
        if lat * lat >= bounds[1, b] * (along * along):
            return False
    x = math.atan2(lat, along) / half
    return d <= max_range * edge_range ** (x * x)


@numba.njit(cache=True, inline="always")
def _nearest_echoes(d, vx, vy, ca, sa, tan_half, half, max_range, edge_range, edge_beam, bounds, per_m, best,
                    pend):
    """One shape's nearest-point echoes into ``best`` (:func:`_echo_one`'s rule 1): from pose i, the
    shape's nearest point at distance d[i], offset (vx[i], vy[i]), echoes when it is 0 away, or in
    the sector, nearer than best[i], within max_range and within the beam pattern's range. Without
    branches first (the sector test is a coin toss from particle to particle), then the beam
    pattern's test (:func:`_in_beam`) of the points beyond its edge range, listed in ``pend``.
    Returns the least d."""
    m = 0
    least = np.inf
    for i in range(d.shape[0]):
        least = min(least, d[i])
        along, lat = vx[i] * ca[i] + vy[i] * sa[i], -vx[i] * sa[i] + vy[i] * ca[i]
        b = best[i]
        seen = (along > 0.0) & (abs(lat) <= along * tan_half) & (d[i] < b) & (d[i] <= max_range)
        best[i] = d[i] if (d[i] == 0.0) | (seen & (d[i] <= edge_beam)) else b
        pend[m] = i
        m += seen & (d[i] > edge_beam)
    for p in range(m):
        i = pend[p]
        if d[i] < best[i] and _in_beam(d[i], vx[i], vy[i], ca[i], sa[i], half, max_range, edge_range, edge_beam,
                                       bounds, per_m):
            best[i] = d[i]
    return least


@numba.njit(cache=True, error_model="numpy")
def cone_echo_bounded_cs(px, py, pth, c, s, sx, sy, bearing, half, rects, circles, critical, max_range,
                         edge_range, blind, bounds, out):
    """:func:`cone_echo_culled_cs` (its reference), the same readings bit for bit with fewer costly
    operations (issue 27, round 11). Per sensor: each kept shape's nearest point from every pose in
    vector arithmetic, then its echoes without branches (:func:`_nearest_echoes`; a nearest-point
    echo is the least over the shapes, so their order does not change it), the beam pattern's
    test by ``bounds`` (:func:`beam_bounds`) before its atan2 and pow (:func:`_in_beam`); the edge
    rays' first hits only over the shapes some pose has within the farthest edge echo it can take
    (min(best, r_max(alpha)) + CULL_MARGIN: a hit is never nearer than its shape's nearest point,
    so the first hit that can echo, and its tie-break, are the same); an edge echo's incidence
    test by the cosine of the critical angle, its acos only within BOUND_MARGIN of it."""
    ch, sh, tan_half = math.cos(half), math.sin(half), math.tan(half)
    cb, sb = cos_sin(bearing)
    crit = _critical_padded(critical, rects.shape[0] + circles.shape[0])
    n = px.shape[0]
    edge_beam = max_range * edge_range
    per_m = bounds.shape[1] / (max_range - edge_beam) if bounds.shape[1] > 0 else 0.0
    x0, y0, ca, sa, best = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    dxe, dye, te, nxe, nye = np.empty((2, n)), np.empty((2, n)), np.empty((2, n)), np.empty((2, n)), np.empty((2, n))
    she = np.empty((2, n), np.int64)
    dk, vx, vy, pend = np.empty(n), np.empty(n), np.empty(n), np.empty(n, np.int64)
    for j in range(sx.shape[0]):
        r_j, c_j, crit_j = _echo_frames(j, px, py, c, s, sx, sy, cb, sb, ch, sh, half, rects, circles, crit,
                                        max_range, x0, y0, ca, sa, dxe, dye, best)
        n_r = r_j.shape[0]
        least = np.empty(n_r + c_j.shape[0])                  # each shape's least distance over the cloud
        for k in range(n_r):
            qx, qy, hx, hy, rc, rs = r_j[k, 0], r_j[k, 1], r_j[k, 2], r_j[k, 3], r_j[k, 4], r_j[k, 5]
            for i in range(n):                                  # _rect_offset's arithmetic, in vectors
                rx, ry = x0[i] - qx, y0[i] - qy
                lx, ly = rc * rx + rs * ry, -rs * rx + rc * ry
                ex, ey = min(max(lx, -hx), hx) - lx, min(max(ly, -hy), hy) - ly
                vx[i], vy[i] = rc * ex - rs * ey, rs * ex + rc * ey
                dk[i] = math.sqrt(vx[i] * vx[i] + vy[i] * vy[i])
            least[k] = _nearest_echoes(dk, vx, vy, ca, sa, tan_half, half, max_range, edge_range, edge_beam,
                                       bounds, per_m, best, pend)
        for q in range(c_j.shape[0]):
            qx, qy, r = c_j[q, 0], c_j[q, 1], c_j[q, 2]
            for i in range(n):                                  # _circle_offset's (0/0 when d = 0: unused)
                fx, fy = qx - x0[i], qy - y0[i]
                dc = math.sqrt(fx * fx + fy * fy)
                dk[i] = max(dc - r, 0.0)
                vx[i], vy[i] = fx * dk[i] / dc, fy * dk[i] / dc
            least[n_r + q] = _nearest_echoes(dk, vx, vy, ca, sa, tan_half, half, max_range, edge_range, edge_beam,
                                             bounds, per_m, best, pend)
        reach = 0.0                                             # the farthest edge echo any pose can take
        for i in range(n):
            reach = max(reach, min(best[i], edge_beam))
        near = least <= reach + CULL_MARGIN                     # the shapes an edge echo can come from
        r_e, c_e, crit_e = r_j[near[:n_r]], c_j[near[n_r:]], crit_j[near]
        cos_crit = np.full(crit_e.shape[0], np.nan)             # NaN: the acos decides
        for k in range(crit_e.shape[0]):
            if 0.0 <= crit_e[k] < 0.5 * math.pi:
                cos_crit[k] = math.cos(crit_e[k])
        _edge_rays(x0, y0, dxe, dye, r_e, c_e, max_range, te, she, nxe, nye)
        for e in range(2):                                      # the +alpha edge, then the -alpha edge
            for i in range(n):
                t, shape = te[e, i], she[e, i]
                if _may_echo(t, shape, best[i], edge_beam):
                    y = min(1.0, max(0.0, -(dxe[e, i] * nxe[e, i] + dye[e, i] * nye[e, i])))
                    if not t > 0.0:
                        echoes = 0.0 <= crit_e[shape]                   # incidence 0
                    elif y >= cos_crit[shape] + BOUND_MARGIN:         # acos decreasing: inc <= crit
                        echoes = True
                    else:
                        echoes = not y <= cos_crit[shape] - BOUND_MARGIN and math.acos(y) <= crit_e[shape]
                    if echoes:
                        best[i] = t
        for i in range(n):
            out[i, j] = max_range if best[i] == np.inf else min(max(best[i], blind), max_range)


@numba.njit(cache=True, parallel=True)
def cone_echo_parallel(px, py, pth, sx, sy, bearing, half, rects, circles, critical, max_range, edge_range,
                       blind, out):
    """:func:`cone_echo` with the poses split over threads (the same arithmetic per reading)."""
    tan_half = math.tan(half)
    for i in numba.prange(px.shape[0]):
        c, s = math.cos(pth[i]), math.sin(pth[i])
        for j in range(sx.shape[0]):
            out[i, j] = _echo_one(px[i] + c * sx[j] - s * sy[j], py[i] + s * sx[j] + c * sy[j], pth[i] + bearing[j],
                                  half, tan_half, rects, circles, critical, max_range, edge_range, blind)


@numba.njit(cache=True)
def _seg_point_dist(ax, ay, bx, by, px, py):
    ex = bx - ax
    ey = by - ay
    l2 = ex * ex + ey * ey
    t = ((px - ax) * ex + (py - ay) * ey) / l2 if l2 > 0.0 else 0.0
    t = min(1.0, max(0.0, t))
    qx = ax + t * ex - px
    qy = ay + t * ey - py
    return math.sqrt(qx * qx + qy * qy)


@numba.njit(cache=True)
def _separated(P, Q):
    """Separating-axis test for two convex polygons (vertices CCW)."""
    for poly in (P, Q):
        n = poly.shape[0]
        for i in range(n):
            ex = poly[(i + 1) % n, 0] - poly[i, 0]
            ey = poly[(i + 1) % n, 1] - poly[i, 1]
            nx, ny = ey, -ex
            pmin = np.inf
            pmax = -np.inf
            for k in range(P.shape[0]):
                v = P[k, 0] * nx + P[k, 1] * ny
                pmin = min(pmin, v)
                pmax = max(pmax, v)
            qmin = np.inf
            qmax = -np.inf
            for k in range(Q.shape[0]):
                v = Q[k, 0] * nx + Q[k, 1] * ny
                qmin = min(qmin, v)
                qmax = max(qmax, v)
            if pmax < qmin or qmax < pmin:
                return True
    return False


@numba.njit(cache=True)
def _poly_poly_dist(P, Q):
    if not _separated(P, Q):
        return 0.0
    best = np.inf
    for A, B in ((P, Q), (Q, P)):
        n = A.shape[0]
        for i in range(n):
            for k in range(B.shape[0]):
                d = _seg_point_dist(A[i, 0], A[i, 1], A[(i + 1) % n, 0], A[(i + 1) % n, 1],
                                    B[k, 0], B[k, 1])
                best = min(best, d)
    return best


@numba.njit(cache=True)
def _poly_point_dist(P, px, py):
    """Distance from a point to a convex polygon (0 inside)."""
    n = P.shape[0]
    inside = True
    best = np.inf
    for i in range(n):
        ax, ay = P[i, 0], P[i, 1]
        bx, by = P[(i + 1) % n, 0], P[(i + 1) % n, 1]
        if (bx - ax) * (py - ay) - (by - ay) * (px - ax) < 0.0:
            inside = False
        best = min(best, _seg_point_dist(ax, ay, bx, by, px, py))
    return 0.0 if inside else best


@numba.njit(cache=True)
def _clearance(poly, rect_polys, circles):
    best = np.inf
    for k in range(rect_polys.shape[0]):
        best = min(best, _poly_poly_dist(poly, rect_polys[k]))
    for k in range(circles.shape[0]):
        d = _poly_point_dist(poly, circles[k, 0], circles[k, 1]) - circles[k, 2]
        best = min(best, max(d, 0.0))
    return best


@numba.njit(cache=True)
def clearance_below(poly, rects, rect_polys, circles, cap):
    """:func:`_clearance` of ``poly`` where that is below ``cap`` (the same value); where it is not,
    some value >= ``cap``. A shape is measured only if the distance from the polygon's vertex
    centroid to it is within ``cap`` plus the polygon's radius about that centroid (the triangle
    inequality: a shape further away is further than ``cap`` from every point of the polygon);
    ``rects`` are the map's rectangles in the order of ``rect_polys``."""
    n = poly.shape[0]
    cx = 0.0
    cy = 0.0
    for v in range(n):
        cx += poly[v, 0]
        cy += poly[v, 1]
    cx /= n
    cy /= n
    pr = 0.0
    for v in range(n):
        pr = max(pr, math.hypot(poly[v, 0] - cx, poly[v, 1] - cy))
    reach = (cap + pr) * (1.0 + 1e-9) + 1e-9        # rounding of the bound: measure rather than skip
    best = np.inf
    for k in range(rect_polys.shape[0]):
        rx = cx - rects[k, 0]
        ry = cy - rects[k, 1]
        lx = rects[k, 4] * rx + rects[k, 5] * ry
        ly = -rects[k, 5] * rx + rects[k, 4] * ry
        ex = max(abs(lx) - rects[k, 2], 0.0)
        ey = max(abs(ly) - rects[k, 3], 0.0)
        if ex * ex + ey * ey > reach * reach:
            continue
        best = min(best, _poly_poly_dist(poly, rect_polys[k]))
    for k in range(circles.shape[0]):
        dx = cx - circles[k, 0]
        dy = cy - circles[k, 1]
        if dx * dx + dy * dy > (reach + circles[k, 2]) ** 2:
            continue
        d = _poly_point_dist(poly, circles[k, 0], circles[k, 1]) - circles[k, 2]
        best = min(best, max(d, 0.0))
    return best


@numba.njit(cache=True)
def sweep_first_hit(u, r, horizon, n, x, y, th, rect, inflation, shrink, use_map, rects, rect_polys, circles,
                    pts, margin, epsilon, floor=np.inf, per_shape=False):
    """``wcnav.agent.safety.CollisionMonitor.time_to_collision``'s sweep of the footprint ``rect``
    (x0, x1, y0, y1, inflated by ``inflation`` against the map) along the arc of (u, r) from the
    pose (x, y, th), against the map and the points ``pts`` (the chair frame), compiled, sample by
    sample up to the first hit (the same arithmetic: ``np.linspace``'s samples, ``safety.arc``,
    ``safety.compose``, :func:`clearance_at`, ``safety._memory_hits``); here, beside the
    clearance kernels, so that its numba cache is rebuilt with theirs. Two shortcuts that cannot
    change a hit: the map's clearance is measured exactly only below a cap beyond ``margin`` +
    ``epsilon``
    (:func:`clearance_below`: a sample further away is no hit, and a start further away makes
    ``d < d_0 - epsilon`` true for every d below the margin either way); a remembered point whose
    offset from the footprint exceeds the margin along an axis is no hit without its hypot.
    The footprint against the map is ``CollisionMonitor.map_clearances``'s: grown by ``inflation``
    or, when that overlaps the map at the start, the first of the nominal and the nominal shrunk by
    ``shrink`` (m, each below ``inflation``) that is clear there, else the last of them.
    A map sample is a hit only below ``floor`` as well (``safety.wall_band``'s hysteresis; inf: off);
    with ``per_shape``, a map hit is "within the margin already" only when a shape it comes that close
    to was within the margin at the start (:func:`_hit_from_inside`), not another one beside the chair.
    Returns the first hit's time — 0 when an obstacle it hits was within the margin already at the
    start (the chair is too close and the command closes in: the time to the margin is 0, however
    coarse the samples) — inf when none."""
    x0, x1, y0, y1 = rect
    cap = 2.0 * (margin + epsilon) + 1.0
    local = np.empty((4, 2))
    poly = np.empty((4, 2))
    c, s = math.cos(th), math.sin(th)
    grow = inflation
    d0 = 0.0                                    # the chosen footprint's clearance at the start (sample 0)
    for g in range(shrink.shape[0] + 2):
        if g == 1:
            grow = 0.0
        elif g > 1:
            grow = -shrink[g - 2]
        if g > 0 and grow >= inflation:
            continue
        local[0, 0], local[0, 1] = x0 - grow, y0 - grow          # geometry.footprint_polygon's order
        local[1, 0], local[1, 1] = x1 + grow, y0 - grow
        local[2, 0], local[2, 1] = x1 + grow, y1 + grow
        local[3, 0], local[3, 1] = x0 - grow, y1 + grow
        if not use_map:
            break
        for v in range(4):
            poly[v, 0] = x + c * local[v, 0] - s * local[v, 1]
            poly[v, 1] = y + s * local[v, 0] + c * local[v, 1]
        d0 = clearance_below(poly, rects, rect_polys, circles, cap)
        if d0 > 0.0:
            break
    poly0 = poly.copy() if per_shape else poly  # the chosen footprint at the start
    lim = margin + 1e-9
    step = horizon / n
    straight = abs(r) < 1e-9
    rad = 0.0 if straight else u / r
    npts = pts.shape[0]
    d0m = np.empty(npts)
    for k in range(n + 1):
        hit = False
        inside = False
        t = horizon if k == n else k * step + 0.0
        a = r * t
        if straight:
            r0, r1 = u * t, 0.0
        else:
            r0, r1 = rad * math.sin(a), rad * (1.0 - math.cos(a))
        if use_map and k > 0:                   # sample 0 is the start: d0, never a hit
            px = x + c * r0 - s * r1
            py = y + s * r0 + c * r1
            pth = th + a
            cp, sp = math.cos(pth), math.sin(pth)
            for v in range(4):
                poly[v, 0] = px + cp * local[v, 0] - sp * local[v, 1]
                poly[v, 1] = py + sp * local[v, 0] + cp * local[v, 1]
            d = clearance_below(poly, rects, rect_polys, circles, cap)
            if d < margin and d < d0 - epsilon and d < floor:
                hit = True
                inside = d0 < margin
                if inside and per_shape:
                    inside = _hit_from_inside(poly, poly0, rect_polys, circles, margin, min(d0 - epsilon, floor))
        if npts:
            ck, sk = math.cos(a), math.sin(a)
            for q in range(npts):
                qx, qy = pts[q, 0] - r0, pts[q, 1] - r1
                lx, ly = ck * qx + sk * qy, -sk * qx + ck * qy
                ex = max(max(x0 - lx, lx - x1), 0.0)
                ey = max(max(y0 - ly, ly - y1), 0.0)
                if k == 0:
                    d0m[q] = math.hypot(ex, ey)
                    continue
                if ex >= lim or ey >= lim:
                    continue
                dq = math.hypot(ex, ey)
                if dq < margin and dq < d0m[q] - epsilon:
                    hit = True
                    inside = inside or d0m[q] < margin
        if hit:
            return 0.0 if inside else t
    return np.inf


@numba.njit(cache=True)
def _hit_from_inside(poly, poly0, rect_polys, circles, margin, below):
    """Is some shape of the map that ``poly`` (a sample of a sweep) comes within ``below`` of
    within ``margin`` of ``poly0`` (the footprint at the sweep's start)?"""
    for k in range(rect_polys.shape[0]):
        if _poly_poly_dist(poly, rect_polys[k]) < below and _poly_poly_dist(poly0, rect_polys[k]) < margin:
            return True
    for k in range(circles.shape[0]):
        cx, cy, rad = circles[k, 0], circles[k, 1], circles[k, 2]
        if (max(_poly_point_dist(poly, cx, cy) - rad, 0.0) < below
                and max(_poly_point_dist(poly0, cx, cy) - rad, 0.0) < margin):
            return True
    return False


@numba.njit(cache=True)
def clearance_at(local, x, y, th, rect_polys, circles):
    c = math.cos(th)
    s = math.sin(th)
    poly = np.empty_like(local)
    for k in range(local.shape[0]):
        poly[k, 0] = x + c * local[k, 0] - s * local[k, 1]
        poly[k, 1] = y + s * local[k, 0] + c * local[k, 1]
    return _clearance(poly, rect_polys, circles)


@numba.njit(cache=True)
def clearances(local, poses, rect_polys, circles, out):
    for i in range(poses.shape[0]):
        out[i] = clearance_at(local, poses[i, 0], poses[i, 1], poses[i, 2], rect_polys, circles)


@numba.njit(cache=True)
def segment_distance(ax, ay, bx, by, rect_polys, circles):
    """The exact distance from the segment a-b to the nearest shape (0 where it touches or crosses one):
    a rectangle by the separating-axis test and the segment-vertex distances, a circle by its centre's
    distance to the segment less the radius."""
    seg = np.empty((2, 2))
    seg[0, 0], seg[0, 1], seg[1, 0], seg[1, 1] = ax, ay, bx, by
    best = np.inf
    for k in range(rect_polys.shape[0]):
        best = min(best, _poly_poly_dist(seg, rect_polys[k]))
    for k in range(circles.shape[0]):
        d = _seg_point_dist(ax, ay, bx, by, circles[k, 0], circles[k, 1]) - circles[k, 2]
        best = min(best, max(d, 0.0))
    return best


@numba.njit(cache=True)
def points_distance(points, rect_polys, circles, out):
    for i in range(points.shape[0]):
        px, py = points[i, 0], points[i, 1]
        best = np.inf
        for k in range(rect_polys.shape[0]):
            best = min(best, _poly_point_dist(rect_polys[k], px, py))
        for k in range(circles.shape[0]):
            d = math.sqrt((px - circles[k, 0]) ** 2 + (py - circles[k, 1]) ** 2) - circles[k, 2]
            best = min(best, max(d, 0.0))
        out[i] = best


@numba.njit(cache=True)
def grid_distance(x0, y0, cell, nx, ny, rect_polys, circles):
    """``points_distance`` of the grid points (x0 + cell j, y0 + cell i), (ny, nx): the same
    values, with a shape skipped where a lower bound of its distance (centre distance minus
    circumradius, less a relative 1e-9) already exceeds the nearest so far."""
    nr = rect_polys.shape[0]
    cx, cy, rad = np.empty(nr), np.empty(nr), np.empty(nr)
    for k in range(nr):
        cx[k] = 0.25 * (rect_polys[k, 0, 0] + rect_polys[k, 1, 0] + rect_polys[k, 2, 0] + rect_polys[k, 3, 0])
        cy[k] = 0.25 * (rect_polys[k, 0, 1] + rect_polys[k, 1, 1] + rect_polys[k, 2, 1] + rect_polys[k, 3, 1])
        r = 0.0
        for v in range(4):
            r = max(r, math.sqrt((rect_polys[k, v, 0] - cx[k]) ** 2 + (rect_polys[k, v, 1] - cy[k]) ** 2))
        rad[k] = r
    out = np.empty((ny, nx))
    for i in range(ny):
        py = y0 + cell * i
        for j in range(nx):
            px = x0 + cell * j
            best = np.inf
            for k in range(nr):
                lb = math.sqrt((px - cx[k]) ** 2 + (py - cy[k]) ** 2) - rad[k]
                if lb - 1e-9 * (1.0 + abs(lb)) > best:
                    continue
                best = min(best, _poly_point_dist(rect_polys[k], px, py))
            for k in range(circles.shape[0]):
                d = math.sqrt((px - circles[k, 0]) ** 2 + (py - circles[k, 1]) ** 2) - circles[k, 2]
                best = min(best, max(d, 0.0))
            out[i, j] = best
    return out


def origin_groups(ox: np.ndarray, oy: np.ndarray) -> np.ndarray:
    """Start indices of the runs of rays that share an origin, and the end (for the kernel)."""
    new_origin = np.flatnonzero(np.r_[True, (np.diff(ox) != 0) | (np.diff(oy) != 0)])
    return np.r_[new_origin, len(ox)].astype(np.int64)


