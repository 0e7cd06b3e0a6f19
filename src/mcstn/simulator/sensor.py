"""A spinning 64-beam LiDAR (HDL-64E-like) and vectorised first-return ray casting.

Everything here is in the *sensor* (velodyne) frame: origin at the optical centre, x forward,
y left, z up, metres. Scene geometry is a set of oriented boxes (:class:`Primitives`) plus a
ground height field (:class:`Ground`, given in the world frame with the sensor pose), both
defined in :mod:`.primitives` and importable from here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcstn.geometry.boxes import rotation_z
from mcstn.simulator.primitives import Ground, Primitives

__all__ = ["GROUND_ID", "NO_HIT", "Ground", "LidarSensor", "Primitives", "Scan"]

GROUND_ID = -1  # ``hit`` value of a ground return
NO_HIT = -2


@dataclass
class LidarSensor:
    """HDL-64E-like spinning LiDAR: 64 beams from +2 to -24.9 deg (upper block 1/3 deg apart,
    lower block ~1/2 deg), ``n_azimuth`` columns per turn, first return, range noise
    ``range_noise`` (m, Gaussian), random dropout, reflectance in [0, 1]. ``height`` is the
    mounting height above the ground (m) used by the world generator."""

    n_beams: int = 64
    n_azimuth: int = 2000
    elevation_top: float = 2.0
    elevation_bottom: float = -24.9
    max_range: float = 120.0
    min_range: float = 1.0
    height: float = 1.73
    range_noise: float = 0.02
    dropout: float = 0.03
    intensity_noise: float = 0.05
    elevation_table: tuple[float, ...] | None = None  # degrees, one per beam (overrides top/bottom)
    chunk: int = 1 << 15  # rays per block in the ground solve (bounds temporary memory)

    def __post_init__(self) -> None:
        self.elevations = self._elevations()  # (B,) radians, descending
        col = (np.arange(self.n_azimuth) + 0.5) / self.n_azimuth
        self.azimuths = -np.pi + 2.0 * np.pi * col  # (A,) radians, ascending
        ce, se = np.cos(self.elevations)[:, None], np.sin(self.elevations)[:, None]
        ca, sa = np.cos(self.azimuths)[None], np.sin(self.azimuths)[None]
        self.directions = np.stack(
            [ce * ca, ce * sa, np.broadcast_to(se, (self.n_beams, self.n_azimuth))], 0
        ).astype(np.float64)  # (3, B, A) unit vectors
        self._elev_ascending = self.elevations[::-1]

    @property
    def n_rays(self) -> int:
        return self.n_beams * self.n_azimuth

    def _elevations(self) -> np.ndarray:
        if self.elevation_table is not None:
            table = np.sort(np.asarray(self.elevation_table, dtype=np.float64))[::-1]
            if len(table) != self.n_beams:
                raise ValueError(f"{len(table)} elevations for {self.n_beams} beams")
            return np.deg2rad(table)
        top, bottom = self.elevation_top, self.elevation_bottom
        if self.n_beams >= 8:
            upper = self.n_beams // 2
            split = (
                top - (upper - 1) / 3.0
                if top - (upper - 1) / 3.0 > bottom
                else 0.5 * (top + bottom)
            )
            up = np.linspace(top, split, upper)
            step = (split - bottom) / (self.n_beams - upper)
            low = np.linspace(split - step, bottom, self.n_beams - upper)
            elev = np.concatenate([up, low])
        else:
            elev = np.linspace(top, bottom, self.n_beams)
        return np.deg2rad(elev)

    # ------------------------------------------------------------------ culling helpers
    def _column_slices(self, az_lo: float, az_hi: float) -> list[tuple[int, int]]:
        """Column ranges covering the azimuth interval [az_lo, az_hi] (radians, az_lo may be
        < -pi or az_hi > pi: wrap-around gives two ranges)."""
        n = self.n_azimuth
        step = 2 * np.pi / n
        lo = int(np.floor((az_lo + np.pi) / step)) - 1
        hi = int(np.ceil((az_hi + np.pi) / step)) + 1
        if hi - lo >= n:
            return [(0, n)]
        lo_m, hi_m = lo % n, hi % n
        if lo_m < hi_m:
            return [(lo_m, hi_m)]
        return [(lo_m, n), (0, hi_m)]

    def _beam_slice(self, el_lo: float, el_hi: float) -> tuple[int, int]:
        """Beam rows (descending elevation) whose elevation lies in [el_lo, el_hi] (+margin)."""
        asc = self._elev_ascending
        margin = 1e-3
        i_lo = int(np.searchsorted(asc, el_lo - margin, side="left"))
        i_hi = int(np.searchsorted(asc, el_hi + margin, side="right"))
        b = self.n_beams
        return b - i_hi, b - i_lo

    def windows(self, prims: Primitives) -> list[list[tuple[int, int, int, int]]]:
        """Per primitive, the (beam0, beam1, col0, col1) ray windows that can hit it."""
        corners_local = np.array(
            [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64
        )
        corners = prims.centres[:, None] + np.einsum(
            "mij,mkj->mki", prims.rot, corners_local[None] * prims.half[:, None]
        )  # (M, 8, 3)
        d_xy = np.hypot(corners[..., 0], corners[..., 1])
        c = prims.centres
        dist_c = np.hypot(c[:, 0], c[:, 1])
        r_xy = np.max(np.hypot(corners[..., 0] - c[:, None, 0], corners[..., 1] - c[:, None, 1]), 1)
        az_c = np.arctan2(c[:, 1], c[:, 0])
        rel = (np.arctan2(corners[..., 1], corners[..., 0]) - az_c[:, None] + np.pi) % (
            2 * np.pi
        ) - np.pi
        z_lo, z_hi = corners[..., 2].min(1), corners[..., 2].max(1)
        d_min = np.maximum(dist_c - r_xy, 1e-3)
        d_max = d_xy.max(1)
        out = []
        for m in range(len(prims)):
            if dist_c[m] <= r_xy[m] * 1.0001 and self._origin_inside_footprint(prims, m):
                cols = [(0, self.n_azimuth)]
            else:
                cols = self._column_slices(az_c[m] + rel[m].min(), az_c[m] + rel[m].max())
            el_hi = np.arctan2(z_hi[m], d_min[m] if z_hi[m] > 0 else d_max[m])
            el_lo = np.arctan2(z_lo[m], d_min[m] if z_lo[m] < 0 else d_max[m])
            b0, b1 = self._beam_slice(el_lo, el_hi)
            if b1 <= b0 or d_min[m] > self.max_range:
                out.append([])
                continue
            out.append([(b0, b1, c0, c1) for c0, c1 in cols])
        return out

    @staticmethod
    def _origin_inside_footprint(prims: Primitives, m: int) -> bool:
        local = -prims.rot[m].T @ prims.centres[m]
        # conservative: inside the bounding sphere in xy of the rotated box
        return bool(np.all(np.abs(local[:2]) <= prims.half[m, :2] * 1.8 + 0.05))

    # ------------------------------------------------------------------ casting
    def ground_ranges(
        self, ground: Ground | None, pose: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Range (B, A) to the ground per ray (inf when none) and cos incidence, for the
        sensor at world ``pose`` = (x, y, z, yaw). Newton's method on the height field from
        the tangent plane under the sensor."""
        t_out = np.full((self.n_beams, self.n_azimuth), np.inf)
        cos_out = np.ones((self.n_beams, self.n_azimuth))
        if ground is None:
            return t_out, cos_out
        x0, y0, z0, yaw = (float(v) for v in pose)
        c, s = np.cos(yaw), np.sin(yaw)
        d = self.directions.reshape(3, -1)
        dxw = c * d[0] - s * d[1]
        dyw = s * d[0] + c * d[1]
        dz = d[2]
        g0, gx0, gy0 = ground.height_grad(np.array(x0), np.array(y0))
        flat_t = t_out.reshape(-1)
        flat_cos = cos_out.reshape(-1)
        for start in range(0, dz.size, self.chunk):
            sl = slice(start, start + self.chunk)
            ex, ey, ez = dxw[sl], dyw[sl], dz[sl]
            denom = ez - (gx0 * ex + gy0 * ey)
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(denom < -1e-6, (g0 - z0) / denom, 2 * self.max_range)
            t = np.clip(t, 0.0, 2 * self.max_range)
            for _ in range(3):
                g, gx, gy = ground.height_grad(x0 + t * ex, y0 + t * ey)
                f = z0 + t * ez - g
                fp = ez - (gx * ex + gy * ey)
                fp = np.where(fp < -1e-4, fp, -1e-4)
                t = np.clip(t - f / fp, 0.0, 2 * self.max_range)
            # the residual before the last step bounds the error after it (Newton)
            ok = (np.abs(f) < 0.05) & (t > self.min_range) & (t < self.max_range)
            flat_t[sl] = np.where(ok, t, np.inf)
            norm = np.sqrt(gx * gx + gy * gy + 1.0)
            flat_cos[sl] = np.abs(-gx * ex - gy * ey + ez) / norm
        return t_out, cos_out

    def cast(
        self,
        prims: Primitives,
        ground: Ground | None,
        pose: np.ndarray,
        rng: np.random.Generator,
        ground_albedo=None,
    ) -> Scan:
        """First-return scan of ``prims`` (sensor frame) and ``ground`` (world frame, sensor at
        world ``pose`` (x, y, z, yaw)). ``ground_albedo(x, y)`` (world) optionally varies the
        ground reflectance. Returns a :class:`Scan`."""
        t_best, cos_g = self.ground_ranges(ground, pose)
        hit = np.where(np.isfinite(t_best), GROUND_ID, NO_HIT).astype(np.int64)
        t_best = np.minimum(t_best, self.max_range)  # nothing beyond the maximum range
        dx, dy, dz = self.directions
        wins = self.windows(prims)
        for m, mwins in enumerate(wins):
            if not mwins:
                continue
            rot, cen, half = prims.rot[m], prims.centres[m], prims.half[m]
            o = -(rot.T @ cen)  # sensor origin in the box frame
            por = float(prims.porosity[m])
            for b0, b1, c0, c1 in mwins:
                ex, ey, ez = dx[b0:b1, c0:c1], dy[b0:b1, c0:c1], dz[b0:b1, c0:c1]
                t_near, t_far = _slab(rot, o, half, ex, ey, ez)
                tb = t_best[b0:b1, c0:c1]
                ok = (t_near <= t_far) & (t_near > self.min_range) & (t_near < tb)
                if por > 0.0:
                    ok &= rng.random(ok.shape) >= por
                if ok.any():
                    tb[ok] = t_near[ok]
                    hit[b0:b1, c0:c1][ok] = m
        return self._finish(t_best, hit, cos_g, prims, pose, rng, ground_albedo)

    def _finish(self, t_best, hit, cos_g, prims, pose, rng, ground_albedo) -> Scan:
        valid = hit != NO_HIT
        t_best = np.where(valid, t_best, np.inf)
        idx = np.flatnonzero(valid)
        t = t_best.reshape(-1)[idx]
        h = hit.reshape(-1)[idx]
        d = self.directions.reshape(3, -1)[:, idx].T  # (N, 3)
        pts = d * t[:, None]
        # reflectance: albedo x Lambert-like incidence term
        inten = np.empty(len(idx))
        is_g = h == GROUND_ID
        if ground_albedo is not None and is_g.any():
            x0, y0, _, yaw = pose
            c, s = np.cos(yaw), np.sin(yaw)
            gp = pts[is_g]
            alb = ground_albedo(x0 + c * gp[:, 0] - s * gp[:, 1], y0 + s * gp[:, 0] + c * gp[:, 1])
        else:
            alb = 0.22
        inten[is_g] = alb * (0.45 + 0.55 * cos_g.reshape(-1)[idx][is_g])
        ob = ~is_g
        if ob.any():
            m = h[ob]
            local = np.einsum("nji,nj->ni", prims.rot[m], pts[ob] - prims.centres[m])
            axis = np.argmax(np.abs(local) / prims.half[m], 1)
            normal = prims.rot[m][np.arange(len(m)), :, axis]  # (n, 3) column = face normal
            cos_i = np.abs(np.einsum("ni,ni->n", normal, d[ob]))
            inten[ob] = prims.albedo[m] * (0.35 + 0.65 * cos_i)
        inten *= 1.0 + self.intensity_noise * rng.standard_normal(len(idx))
        inten = np.clip(inten, 0.0, 0.99)
        # dropout: base rate, more at long range and on dark surfaces
        # dark surfaces (tyres, black paint, glass) return weakly: most such returns are lost
        p_drop = (
            self.dropout
            + 0.25 * (t / self.max_range) ** 2
            + 0.8 * np.clip(1.0 - inten / 0.03, 0.0, 1.0)
        )
        keep = rng.random(len(idx)) >= p_drop
        t_noisy = t + self.range_noise * rng.standard_normal(len(idx))
        pts = d * t_noisy[:, None]
        own = prims.owner if len(prims) else np.full(1, -1)
        owner_grid = np.where(hit >= 0, own[np.maximum(hit, 0)], -1)
        owner = owner_grid.reshape(-1)[idx]
        points = np.concatenate([pts, inten[:, None]], 1)[keep].astype(np.float32)
        return Scan(points=points, owner=owner[keep], t_best=t_best, owner_grid=owner_grid)

    def box_visibility(self, box: np.ndarray, owner: int, scan: Scan) -> tuple[int, int]:
        """(visible, occluded) ray counts of the label box (7,) (sensor frame) of object
        ``owner``: rays whose first hit is the object, and rays entering the box that hit
        something else at least 0.1 m in front of it."""
        box = np.asarray(box, dtype=np.float64)
        prim = Primitives(
            box[None, :3].copy(),
            box[None, [4, 3, 5]] / 2.0,
            rotation_z(np.array([box[6]])),
            np.zeros(1),
            np.zeros(1),
            np.zeros(1, dtype=np.int64),
        )
        dx, dy, dz = self.directions
        rot, half = prim.rot[0], prim.half[0]
        o = -(rot.T @ prim.centres[0])
        vis = occ = 0
        for b0, b1, c0, c1 in self.windows(prim)[0]:
            ex, ey, ez = dx[b0:b1, c0:c1], dy[b0:b1, c0:c1], dz[b0:b1, c0:c1]
            t_near, t_far = _slab(rot, o, half, ex, ey, ez)
            enters = (t_near <= t_far) & (t_far > self.min_range) & (t_near < self.max_range)
            vis += int(np.count_nonzero(scan.owner_grid[b0:b1, c0:c1] == owner))
            occ += int(np.count_nonzero(enters & (scan.t_best[b0:b1, c0:c1] < t_near - 0.1)))
        return vis, occ


def _slab(rot, o, half, ex, ey, ez):
    """Slab-method entry/exit ranges (m) of rays from the frame origin with directions (ex,
    ey, ez) through a box (``rot`` box -> frame, ``o`` = frame origin in box coordinates)."""
    t_near = t_far = None
    for k in range(3):
        dk = rot[0, k] * ex + rot[1, k] * ey + rot[2, k] * ez
        dk = np.where(np.abs(dk) < 1e-9, 1e-9, dk)
        inv = 1.0 / dk
        t1 = (-half[k] - o[k]) * inv
        t2 = (half[k] - o[k]) * inv
        lo = np.minimum(t1, t2)
        hi = np.maximum(t1, t2)
        t_near = lo if t_near is None else np.maximum(t_near, lo)
        t_far = hi if t_far is None else np.minimum(t_far, hi)
    return t_near, t_far


@dataclass
class Scan:
    """One scan: ``points`` (N, 4) float32 x, y, z (sensor frame, m) and reflectance;
    ``owner`` (N,) object index of each point (-1 = ground/background); ``t_best`` (B, A)
    first-hit range before noise/dropout (inf = none) and ``owner_grid`` (B, A) object index
    of each ray's first hit (-1 = none/ground/static), used for occlusion statistics."""

    points: np.ndarray
    owner: np.ndarray
    t_best: np.ndarray
    owner_grid: np.ndarray
