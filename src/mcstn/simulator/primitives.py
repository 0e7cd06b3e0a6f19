"""What the simulated LiDAR sees: oriented boxes (:class:`Primitives`, in any one frame) and
the ground height field (:class:`Ground`, world frame). Metres, z up.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Primitives:
    """Oriented boxes: ``centres`` (M, 3) m, ``half`` (M, 3) half sizes m (along the box's own
    x, y, z), ``rot`` (M, 3, 3) box -> frame rotation, ``albedo`` (M,) in [0, 1], ``porosity``
    (M,) chance a ray passes through (vegetation, glass), ``owner`` (M,) object index or -1."""

    centres: np.ndarray
    half: np.ndarray
    rot: np.ndarray
    albedo: np.ndarray
    porosity: np.ndarray
    owner: np.ndarray

    @classmethod
    def empty(cls) -> Primitives:
        return cls(
            np.zeros((0, 3)),
            np.zeros((0, 3)),
            np.zeros((0, 3, 3)),
            np.zeros(0),
            np.zeros(0),
            np.zeros(0, dtype=np.int64),
        )

    def __len__(self) -> int:
        return len(self.centres)

    @staticmethod
    def concat(items: list[Primitives]) -> Primitives:
        items = [p for p in items if len(p)]
        if not items:
            return Primitives.empty()
        return Primitives(
            *(
                np.concatenate([getattr(p, f) for p in items])
                for f in ("centres", "half", "rot", "albedo", "porosity", "owner")
            )
        )

    def select(self, mask: np.ndarray) -> Primitives:
        return Primitives(
            self.centres[mask],
            self.half[mask],
            self.rot[mask],
            self.albedo[mask],
            self.porosity[mask],
            self.owner[mask],
        )

    def transformed(self, rotation: np.ndarray, translation: np.ndarray) -> Primitives:
        """Apply ``p -> rotation @ p + translation`` (rotation (3, 3))."""
        return Primitives(
            self.centres @ rotation.T + translation,
            self.half,
            np.einsum("ij,mjk->mik", rotation, self.rot),
            self.albedo,
            self.porosity,
            self.owner,
        )


@dataclass
class Ground:
    """Height field in the world frame: ``z = z0 + sx x + sy y + sum_k a_k sin(kx_k x + ky_k
    y + phi_k)`` (metres); ``waves`` (K, 4) rows (a, kx, ky, phi). ``albedo`` is the mean
    reflectance of the surface (asphalt ~0.2)."""

    z0: float = 0.0
    slope: tuple[float, float] = (0.0, 0.0)
    waves: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    albedo: float = 0.22

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        z = self.z0 + self.slope[0] * x + self.slope[1] * y
        for a, kx, ky, phi in self.waves:
            z = z + a * np.sin(kx * x + ky * y + phi)
        return z

    def height_grad(
        self, x: np.ndarray, y: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(z, dz/dx, dz/dy) at (x, y)."""
        z = self.z0 + self.slope[0] * x + self.slope[1] * y
        gx = np.full_like(z, self.slope[0])
        gy = np.full_like(z, self.slope[1])
        for a, kx, ky, phi in self.waves:
            arg = kx * x + ky * y + phi
            z = z + a * np.sin(arg)
            c = a * np.cos(arg)
            gx = gx + kx * c
            gy = gy + ky * c
        return z, gx, gy
