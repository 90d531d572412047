"""Rendering: ground texture and horizon panorama per scene, the background per frame, people and benches on it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from pairint.data.synthetic.bodies import Shape, _draw_shape
from pairint.data.synthetic.camera import Camera
from pairint.data.synthetic.motion import Bench, SimScene


@dataclass
class _Assets:
    ground: list[tuple[np.ndarray, int, int]]  # per mip level: texture window (uint8 BGR), first column, row
    px_per_m: float
    pano: np.ndarray  # 360-degree background panorama (uint8 BGR), rows from elevation el_top downwards
    el_top: float
    el_bottom: float
    fog: np.ndarray  # BGR float32
    fog_m: float


def _noise(rng, shape, cells: tuple[int, int]) -> np.ndarray:
    """Smooth value noise: a (cells) grid of random values resized to shape (rows, cols)."""
    small = rng.standard_normal((max(2, cells[0]), max(2, cells[1]))).astype(np.float32)
    return cv2.resize(small, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC)


def _periodic_noise(rng, n: int, beta: float) -> np.ndarray:
    """(n, n) seamless noise with a 1/f^beta amplitude spectrum (texture at every scale), unit std."""
    fy = np.fft.fftfreq(n)[:, None]
    fx = np.fft.rfftfreq(n)[None, :]
    freq = np.sqrt(fx * fx + fy * fy)
    freq[0, 0] = 1.0
    amp = freq ** -beta
    amp[0, 0] = 0.0
    spec = amp * (rng.standard_normal(amp.shape) + 1j * rng.standard_normal(amp.shape))
    out = np.fft.irfft2(spec, s=(n, n))
    return (out / (out.std() + 1e-12)).astype(np.float32)


def _scene_assets(sim: SimScene) -> _Assets:
    p = sim.params
    rng = np.random.default_rng([int(p["seed"]), sim.index, 1])  # separate stream: labels never depend on it
    s = float(p["texture_px_per_m"])
    n = int(p["texture_size_px"])  # a periodic (tileable) texture of n / s metres, repeated over the plane
    base = np.array([rng.uniform(60, 170)] * 3, dtype=np.float32) * rng.uniform(0.85, 1.15, 3).astype(np.float32)
    if rng.random() < 0.3:  # grass
        base = np.array([rng.uniform(40, 80), rng.uniform(110, 160), rng.uniform(60, 100)], dtype=np.float32)
    lum = 14.0 * _periodic_noise(rng, n, beta=1.8) + 11.0 * _periodic_noise(rng, n, beta=0.7)
    if rng.random() < 0.6:  # paving joints, a whole number of tiles per period so the texture stays seamless
        tiles = int(rng.integers(max(1, int(n / s / 1.0)), int(n / s / 0.4) + 1))
        period = n / tiles
        idx = np.arange(n) % period
        near_joint = np.minimum(idx, period - idx) < max(1.0, 0.015 * s)
        lum -= 35.0 * (near_joint[:, None] | near_joint[None, :])
    tex = np.clip(base[None, None, :] + lum[..., None], 0, 255).astype(np.uint8)
    margin = int(0.1 * s) + 2
    for _ in range(int(n * n / (s * s) * 0.3)):  # stains, leaves (kept off the seams)
        r_, c_ = rng.integers(margin, n - margin, size=2)
        cv2.circle(tex, (int(c_), int(r_)), int(rng.integers(2, max(3, int(0.08 * s)))),
                   tuple(int(v) for v in np.clip(base * rng.uniform(0.5, 1.3), 0, 255)), -1)
    pyr = [tex]
    while pyr[-1].shape[0] > 16 and len(pyr) < 7:
        pad = 8  # wrap-padded before downsampling, so the smaller level stays periodic
        big = np.pad(pyr[-1], ((pad, pad), (pad, pad), (0, 0)), mode="wrap")
        m = pyr[-1].shape[0] // 2
        pyr.append(cv2.pyrDown(big)[pad // 2:pad // 2 + m, pad // 2:pad // 2 + m].copy())
    # Each level is unrolled into a window around the camera's path, as far as that level is ever used
    # (warping inside the source image is several times faster than wrapping at its border).
    cam = sim.camera
    cy = max(float(cam.C[:, 1].min()), 1e-3)
    centre = cam.C[:, [0, 2]].mean(0)
    travel = float(np.linalg.norm(cam.C[:, [0, 2]] - centre, axis=1).max())
    d_far = 2.3 * float(p["fog_m"])  # fog is complete (> 99.5 %) beyond this
    ground = []
    for li, lev in enumerate(pyr):
        last = li == len(pyr) - 1
        # farthest distance at which this level gets weight: footprint (see _background) < 2^(li+1) texels
        d_max = d_far if last else min(d_far, (2.0 ** (li + 1) * cam.f * math.sqrt(cy) / s) ** (2 / 3))
        half = int(math.ceil((d_max + travel + 1.0) * s / 2.0 ** li)) + 2
        nl = lev.shape[0]
        cj = int(round(centre[0] * s / 2.0 ** li))
        ci = int(round(-centre[1] * s / 2.0 ** li))
        j0, i0 = cj - half, ci - half
        cols = np.arange(j0, j0 + 2 * half) % nl
        rows = np.arange(i0, i0 + 2 * half) % nl
        ground.append((np.ascontiguousarray(lev[rows][:, cols]), j0, i0))
    # panorama: sky gradient, buildings and trees on the horizon
    # as fine as the image at its centre, and as high as the camera ever looks
    pw = int(math.ceil(2 * math.pi * cam.f / 64.0)) * 64
    el_top = min(math.radians(89), float(np.arcsin(np.clip(cam.R[:, 2, 1], -1, 1)).max())
                 + math.atan(math.hypot(cam.width / 2, cam.height / 2) / cam.f) + math.radians(3))
    el_bottom = math.radians(-10)
    if el_top <= el_bottom:  # a steep narrow camera never sees the horizon (was a negative panorama height)
        el_top = math.radians(1.0)
    ph = int(pw * (el_top - el_bottom) / (2 * math.pi))
    hz = int(ph * el_top / (el_top - el_bottom))  # horizon row
    sky_top = np.array([rng.uniform(170, 230), rng.uniform(130, 180), rng.uniform(80, 130)])
    sky_low = np.array([235, 220, 205]) * rng.uniform(0.85, 1.0)
    tcol = np.linspace(0, 1, ph, dtype=np.float32)[:, None, None]
    pano = (sky_top * (1 - tcol) + sky_low * tcol).astype(np.float32) + 10.0 * _noise(rng, (ph, pw), (6, 60))[..., None]
    pano = np.clip(pano, 0, 255).astype(np.uint8)  # sky gradient with clouds
    px_per_rad = pw / (2 * math.pi)
    unit = px_per_rad / 600.0  # window sizes scale with the panorama
    x = 0
    while x < pw:  # buildings
        bw = int(rng.uniform(0.1, 0.5) * px_per_rad)
        bh = int(math.radians(rng.uniform(4, 28)) * px_per_rad)
        colour = tuple(int(v) for v in rng.uniform(60, 200, 3))
        cv2.rectangle(pano, (x, hz - bh), (x + bw, hz + 5), colour, -1)
        win = tuple(int(v * 0.6) for v in colour)
        step_x, step_y = max(2, int(rng.integers(8, 18) * unit)), max(2, int(rng.integers(10, 20) * unit))
        for wx in range(x + int(4 * unit), x + bw - int(6 * unit), step_x):
            for wy in range(hz - bh + int(5 * unit), hz - int(6 * unit), step_y):
                cv2.rectangle(pano, (wx, wy), (wx + step_x // 2, wy + step_y // 2), win, -1)
        x += bw + int(rng.integers(0, 40) * unit)
    for _ in range(int(rng.integers(15, 40))):  # trees
        tx = int(rng.integers(0, pw))
        tr = int(math.radians(rng.uniform(2, 7)) * px_per_rad)
        green = (int(rng.uniform(20, 70)), int(rng.uniform(70, 140)), int(rng.uniform(20, 70)))
        cv2.rectangle(pano, (tx - tr // 6, hz - tr), (tx + tr // 6, hz + 4), (30, 50, 70), -1)
        for _ in range(6):
            off = rng.normal(0, tr / 3, 2).astype(int)
            cv2.circle(pano, (tx + off[0], hz - int(1.5 * tr) + off[1]), int(tr * rng.uniform(0.4, 0.8)), green, -1)
    pano = np.clip(pano.astype(np.float32) + 12.0 * _noise(rng, (ph, pw), (ph // 4, pw // 4))[..., None], 0, 255)
    fog = (0.5 * sky_low + 0.5 * base.astype(np.float64)).astype(np.float32)
    pano[hz:] = fog  # below the horizon only the ground is ever visible; fog colour makes the seam soft
    return _Assets(ground=ground, px_per_m=s, pano=pano.astype(np.uint8), el_top=el_top,
                   el_bottom=el_bottom, fog=fog, fog_m=float(p["fog_m"]))


@dataclass
class _Grid:
    """Per-scene pixel geometry: normalised image coordinates at full resolution (for the exact horizon) and
    on a coarse grid (for the smooth per-pixel quantities: mip level, fog, panorama lookup)."""

    xn: np.ndarray  # (1, W) float32
    yn: np.ndarray  # (H, 1) float32
    coarse_rays: np.ndarray  # (ch, cw, 3) float64
    K_inv: np.ndarray  # pixel (u, v, 1) -> camera ray


_COARSE = 4  # coarse grid step in pixels


def _pixel_grid(cam: Camera) -> _Grid:
    W, H, f = cam.width, cam.height, cam.f
    K_inv = np.array([[1 / f, 0, (0.5 - W / 2) / f], [0, 1 / f, (0.5 - H / 2) / f], [0, 0, 1]])
    cw, ch = math.ceil(W / _COARSE), math.ceil(H / _COARSE)
    # sample where cv2.resize(coarse -> full, INTER_LINEAR) puts the coarse pixel centres
    uc = (np.arange(cw) + 0.5) * W / cw - 0.5
    vc = (np.arange(ch) + 0.5) * H / ch - 0.5
    u, v = np.meshgrid(uc, vc)
    coarse = np.stack([u, v, np.ones_like(u)], -1) @ K_inv.T
    xn = ((np.arange(W) + 0.5 - W / 2) / f).astype(np.float32)[None, :]
    yn = ((np.arange(H) + 0.5 - H / 2) / f).astype(np.float32)[:, None]
    return _Grid(xn=xn, yn=yn, coarse_rays=coarse, K_inv=K_inv)


def _background(sim: SimScene, assets: _Assets, k: int, grid: _Grid) -> np.ndarray:
    """Ground plane (exact perspective, mip-mapped, fogged) and horizon panorama as seen at frame k."""
    cam = sim.camera
    H, W = cam.height, cam.width
    R, C = cam.R[k], cam.C[k]
    cy = max(float(C[1]), 1e-3)
    # exact ground mask: the world-vertical component of a pixel's ray is linear in the image coordinates
    dy_full = np.float32(R[0, 1]) * grid.xn + np.float32(R[1, 1]) * grid.yn + np.float32(R[2, 1])
    ground = dy_full < -1e-5
    # smooth quantities on the coarse grid, upsampled
    d = grid.coarse_rays @ R
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    far = 1e4
    t = np.where(dy < -1e-5, cy / np.maximum(-dy, 1e-5), far)
    dist = np.minimum(t * np.linalg.norm(d, axis=-1), far)  # sky samples count as far: fog at the seam
    footprint = dist ** 1.5 / (cam.f * math.sqrt(cy)) * assets.px_per_m
    n_lev = len(assets.ground)
    level = np.clip(np.log2(np.maximum(footprint, 1e-6)), 0, n_lev - 1)
    fog_w = 1.0 - np.exp(-(dist / assets.fog_m) ** 2)
    fwd_yaw = math.atan2(R[2, 0], R[2, 2])
    f0 = np.array([math.sin(fwd_yaw), 0.0, math.cos(fwd_yaw)])
    r0 = np.array([math.cos(fwd_yaw), 0.0, -math.sin(fwd_yaw)])
    az_rel = np.arctan2(d @ r0, d @ f0)  # continuous over the image (field of view < 180 degrees)
    el = np.arctan2(dy, np.sqrt(dx * dx + dz * dz))
    ph, pw = assets.pano.shape[:2]
    mx = (fwd_yaw / (2 * math.pi)) % 1.0 * pw + az_rel * pw / (2 * math.pi)
    my = (assets.el_top - el) / (assets.el_top - assets.el_bottom) * ph
    level_coarse = level
    level, fog_w, mx, my = (cv2.resize(a.astype(np.float32), (W, H), interpolation=cv2.INTER_LINEAR)
                            for a in (level, fog_w, mx, my))
    ch = level_coarse.shape[0]
    img = np.empty((H, W, 3), np.float32)
    sky_rows = np.flatnonzero((~ground).any(1))
    if sky_rows.size:
        r0_, r1_ = sky_rows[0], sky_rows[-1] + 1
        img[r0_:r1_] = cv2.remap(assets.pano, mx[r0_:r1_], my[r0_:r1_], cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_WRAP)
    g_rows = np.flatnonzero(ground.any(1))
    if g_rows.size:
        r0_, r1_ = g_rows[0], g_rows[-1] + 1
        # pixel -> ground (X, Z) homography: intersect each ray with Y = 0
        E = R.T @ grid.K_inv
        M = np.stack([C[0] * E[1] - cy * E[0], C[2] * E[1] - cy * E[2], E[1]])
        out = np.zeros((r1_ - r0_, W, 3), np.float32)
        lev = level[r0_:r1_]
        fog_colour = tuple(float(v) for v in assets.fog)
        for li, (tex, j0, i0) in enumerate(assets.ground):
            # the rows where this level has weight, from the coarse grid (one coarse row of margin)
            crow = np.flatnonzero((np.abs(level_coarse - li) < 1).any(1))
            if not crow.size:
                continue
            a_ = max(r0_, int((max(crow[0] - 1, 0)) * H / ch)) - r0_
            b_ = min(r1_, int(math.ceil((min(crow[-1] + 2, ch)) * H / ch))) - r0_
            if b_ <= a_:
                continue
            wgt = np.clip(1.0 - np.abs(lev[a_:b_] - li), 0, 1)
            sc = assets.px_per_m / 2.0 ** li
            off = 0.5 / 2.0 ** li - 0.5  # pyramid pixel centres
            shift = np.array([[1, 0, 0], [0, 1, r0_ + a_], [0, 0, 1]], dtype=np.float64)  # output row offset
            A = np.array([[sc, 0, off - j0], [0, -sc, off - i0], [0, 0, 1]]) @ M @ shift
            part = cv2.warpPerspective(tex, A, (W, int(b_ - a_)), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                       borderMode=cv2.BORDER_CONSTANT, borderValue=fog_colour)
            out[a_:b_] += wgt[..., None] * part
        fw = fog_w[r0_:r1_, :, None]
        out = out * (1 - fw) + assets.fog * fw
        img[r0_:r1_] = np.where(ground[r0_:r1_, :, None], out, img[r0_:r1_])
    return np.clip(img, 0, 255).astype(np.uint8)


def _bench_shape(bench: Bench, cam: Camera, k: int, near: float) -> tuple[Shape, float] | None:
    polys, depth = [], []
    ref_u = None
    for corners in bench.corners:
        uv, z = cam.project(corners, k)
        if float(z.min()) < near:
            return None
        if cam.panoramic:
            ref_u = float(uv[0, 0]) if ref_u is None else ref_u
            uv = cam.unwrap(uv, ref_u)
        polys.append(cv2.convexHull(uv.astype(np.float32)).reshape(-1, 2).astype(np.float64))
        depth.append(float(z.mean()))
    wood = (40, 75, 115)
    shape = Shape(lines=np.zeros((0, 4)), widths=np.zeros(0, np.int64), polys=polys, circles=np.zeros((0, 3)),
                  colours={("p", i): wood for i in range(len(polys))}, order=[("p", i) for i in range(len(polys))])
    return shape, float(np.mean(depth))


def render_frame(sim: SimScene, k: int, assets: _Assets | None = None, background: np.ndarray | None = None,
                 grid: "_Grid | None" = None) -> np.ndarray:
    """The BGR image of frame k: background, then benches and people far to near."""
    if background is None:
        assets = assets or _scene_assets(sim)
        background = scene_background(sim, assets, k, grid)
    img = background.copy()
    near = float(sim.params["near_m"])
    figs = {f.track_id: f for f in sim.figures[k]}
    on_bench = {tid for b in sim.benches for tid in b.members}
    items = []  # (depth, shapes in drawing order)
    for f in figs.values():
        if f.track_id not in on_bench:
            items.append((f.depth, [f.shape]))
    for b in sim.benches:
        out = _bench_shape(b, sim.camera, k, near)
        sitters = sorted((figs[t] for t in b.members if t in figs), key=lambda f: -f.depth)
        if out is None:
            items.extend((f.depth, [f.shape]) for f in sitters)
            continue
        shape, depth = out
        # sitters are drawn right after their own bench (benches face the camera)
        items.append((depth, [shape] + [f.shape for f in sitters]))
    W = sim.camera.width
    for _, shapes in sorted(items, key=lambda it: -it[0]):
        for shape in shapes:
            _draw_shape(img, shape)
            if sim.camera.panoramic:  # the part beyond the seam shows at the other edge
                x0, _, x1, _ = shape.extent()
                if x0 < 0:
                    _draw_shape(img, shape, origin=(-W, 0.0))
                if x1 > W:
                    _draw_shape(img, shape, origin=(W, 0.0))
    return img


def _panorama_background(sim: SimScene, assets: _Assets, k: int) -> np.ndarray:
    """Ground plane and horizon as seen at frame k by the cylindrical (360-degree) camera: every pixel's ray
    is intersected with the ground and looked up (remap) in the mip level its footprint calls for."""
    cam = sim.camera
    H, W, f = cam.height, cam.width, cam.f
    R, C = cam.R[k], cam.C[k]
    cy = max(float(C[1]), 1e-3)
    az = ((np.arange(W) + 0.5 - W / 2.0) / f).astype(np.float32)
    yv = ((np.arange(H) + 0.5 - H / 2.0) / f).astype(np.float32)
    rays = np.empty((H, W, 3), np.float32)  # camera frame: x right, y down, z forward
    rays[..., 0] = np.sin(az)[None, :]
    rays[..., 1] = yv[:, None]
    rays[..., 2] = np.cos(az)[None, :]
    d = rays @ R.astype(np.float32)  # world directions (R maps world -> camera)
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    ground = dy < -1e-5
    far = np.float32(1e4)
    t = np.where(ground, cy / np.maximum(-dy, 1e-5), far).astype(np.float32)
    dist = np.minimum(t * np.linalg.norm(d, axis=-1), far)
    ph, pw = assets.pano.shape[:2]
    mx = ((np.arctan2(dx, dz) / (2 * math.pi)) % 1.0 * pw).astype(np.float32)
    el = np.arctan2(dy, np.sqrt(dx * dx + dz * dz))
    my = ((assets.el_top - el) / (assets.el_top - assets.el_bottom) * ph).astype(np.float32)
    img = cv2.remap(assets.pano, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP).astype(np.float32)
    rows = np.flatnonzero(ground.any(1))
    if rows.size:
        r0, r1 = rows[0], rows[-1] + 1
        gx = (C[0] + t[r0:r1] * dx[r0:r1]).astype(np.float32)
        gz = (C[2] + t[r0:r1] * dz[r0:r1]).astype(np.float32)
        footprint = dist[r0:r1] ** 1.5 / (f * math.sqrt(cy)) * assets.px_per_m
        level = np.clip(np.log2(np.maximum(footprint, 1e-6)), 0, len(assets.ground) - 1)
        out = np.zeros((r1 - r0, W, 3), np.float32)
        fog_colour = tuple(float(v) for v in assets.fog)
        for li, (tex, j0, i0) in enumerate(assets.ground):
            wgt = np.clip(1.0 - np.abs(level - li), 0, 1)
            band = np.flatnonzero((wgt > 0).any(1))
            if not band.size:
                continue
            a, b = band[0], band[-1] + 1
            sc = assets.px_per_m / 2.0 ** li
            off = 0.5 / 2.0 ** li - 0.5  # pyramid pixel centres, as in _background
            part = cv2.remap(tex, gx[a:b] * sc + (off - j0), -gz[a:b] * sc + (off - i0), cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_CONSTANT, borderValue=fog_colour)
            out[a:b] += wgt[a:b, :, None] * part
        fw = (1.0 - np.exp(-(dist[r0:r1] / assets.fog_m) ** 2))[..., None]
        out = out * (1 - fw) + assets.fog * fw
        img[r0:r1] = np.where(ground[r0:r1, :, None], out, img[r0:r1])
    return np.clip(img, 0, 255).astype(np.uint8)


def scene_background(sim: SimScene, assets: _Assets, k: int, grid: "_Grid | None") -> np.ndarray:
    """The background of frame k for either projection (``grid``: from :func:`_pixel_grid`, pinhole only)."""
    if sim.camera.panoramic:
        return _panorama_background(sim, assets, k)
    return _background(sim, assets, k, grid if grid is not None else _pixel_grid(sim.camera))
