"""The robot's 3D map: a voxel-grid point cloud grown observation by observation.

The paper builds its 3D map by registering the RGB-D images taken at the observation viewpoints with
the robot's pose (Sec. III-C, with PCL). Here the images arrive as coloured world points (the pose is
the true one) and are accumulated on a voxel grid of edge ``voxel_size_m``: the cloud holds one point
per occupied voxel, at the voxel's centre. Each :meth:`VoxelCloud.add` returns a
:class:`~planner.mission.snapshot.CloudChunk` with only the voxels that batch made new, so a viewer can
send chunk after chunk and never resend the growing cloud (the chunks are immutable).

Colour of a new voxel: the colour of the first point of the batch (in the order given) that fell into
it. Points of later batches that fall into an existing voxel change nothing.

Voxel set: the voxel ``(i, j, k) = floor(p / voxel_size_m)`` is packed into one int64 key (21 bits per
axis, +-2^20 voxels, i.e. +-20 km at 2 cm) and kept in an open-addressing hash table (linear probing,
splitmix64 hash, at most half full), vectorised with numpy. In each round every pending key reads its
slot: keys that find themselves are done; all keys that find the slot empty compete for it, the
smallest point index wins (``np.minimum.at``) and writes its key, which makes it the new voxel's first
point and settles its copies; every other key probes the next slot. A batch settles in a handful of
rounds with no Python loop over points and no sort, so its cost is linear in its size; the cloud's
size only matters through the memory caches (``planner.bench.camera`` measures one image added to an
empty cloud and to a 3-million-voxel one: about 1.4 times slower). Before hashing, runs of equal consecutive keys (neighbouring pixels of an image row in
one voxel) are collapsed in one linear pass, and with ``row_stride`` also keys equal to the key one
image row earlier (or one row earlier and one to either side).
"""

from __future__ import annotations

import numpy as np

from planner.mission.snapshot import CloudChunk

_BITS = 21
_BIAS = 1 << (_BITS - 1)
_AXIS_MASK = (1 << _BITS) - 1
_EMPTY = -1
_NO_POINT = np.iinfo(np.int32).max
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_MIN_TABLE_BITS = 16


class VoxelCloud:
    """A coloured point cloud on a voxel grid, grown in chunks of new voxels.

    Args:
        voxel_size_m: voxel edge, metres, > 0.
    """

    def __init__(self, voxel_size_m: float) -> None:
        if not (voxel_size_m > 0 and np.isfinite(voxel_size_m)):
            raise ValueError(f"voxel_size_m must be positive and finite, got {voxel_size_m}")
        self.voxel_size_m = float(voxel_size_m)
        self._chunks: list[CloudChunk] = []
        self._count = 0
        self._table_bits = _MIN_TABLE_BITS
        self._table = np.full(1 << self._table_bits, _EMPTY, dtype=np.int64)
        # Per-slot scratch for "smallest point index per slot", kept all _NO_POINT between calls.
        self._scratch = np.full(1 << self._table_bits, _NO_POINT, dtype=np.int32)

    def __len__(self) -> int:
        """Number of voxels (points) in the cloud."""
        return self._count

    @property
    def chunks(self) -> tuple[CloudChunk, ...]:
        """Every chunk so far, oldest first; ``chunks[i].index == i``."""
        return tuple(self._chunks)

    def points(self) -> np.ndarray:
        """(N, 3) float32 all voxel centres, world frame, metres, in chunk order."""
        if not self._chunks:
            return np.zeros((0, 3), dtype=np.float32)
        return np.concatenate([c.points_xyz_m for c in self._chunks])

    def colors(self) -> np.ndarray:
        """(N, 3) uint8 colours matching :meth:`points`."""
        if not self._chunks:
            return np.zeros((0, 3), dtype=np.uint8)
        return np.concatenate([c.colors_rgb for c in self._chunks])

    def reserve(self, voxels: int) -> None:
        """Make room for ``voxels`` voxels in total, so that adds up to that size never pause to grow
        (and rehash) the table. Growth otherwise happens by doubling, amortised O(1) per voxel."""
        if voxels < 0:
            raise ValueError(f"voxels must be >= 0, got {voxels}")
        self._reserve(int(voxels))

    def voxel_keys(self, points_xyz_m: np.ndarray) -> np.ndarray:
        """(N,) int64 packed keys of the voxels ``floor(p / voxel_size_m)`` (computed in float64) of
        (N, 3) world points, metres; see the module docstring."""
        points = np.asarray(points_xyz_m)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"points_xyz_m must be (N, 3), got shape {points.shape}")
        q = points.astype(np.float64)
        q /= self.voxel_size_m
        np.floor(q, out=q)
        # Written so that NaN fails too (every comparison with NaN is False).
        if q.size and not (q.min() >= -_BIAS and q.max() < _BIAS):
            axis = next(
                a for a in range(3) if not (-_BIAS <= q[:, a].min() and q[:, a].max() < _BIAS)
            )
            raise ValueError(
                f"points must be finite and within +-{_BIAS * self.voxel_size_m:.0f} m of the origin "
                f"to be voxelised (axis {axis} spans {points[:, axis].min()} to {points[:, axis].max()} m)"
            )
        qi = q.astype(np.int64)
        qi += _BIAS
        keys = qi[:, 0] << (2 * _BITS)
        keys |= qi[:, 1] << _BITS
        keys |= qi[:, 2]
        return keys

    def add(
        self, points_xyz_m: np.ndarray, colors_rgb: np.ndarray, row_stride: int | None = None
    ) -> CloudChunk:
        """Add a batch of coloured points; returns (and keeps) the chunk of voxels it made new.

        Args:
            points_xyz_m: (N, 3) float world points, metres (finite).
            colors_rgb: (N, 3) uint8 their colours.
            row_stride: a speed hint for points that are an image's pixels in row-major order: the
                image width. A point in the same voxel as the point ``row_stride`` (or one less or
                one more) places earlier (usually the pixel above, or diagonally above) is then
                dropped before hashing. It never changes the result, only how fast it is found.
        Returns:
            Chunk number ``len(self.chunks) - 1``: (K, 3) float32 centres of the K new voxels and
            their (K, 3) uint8 colours (K may be 0), in the order of each voxel's first point.
        """
        points = np.asarray(points_xyz_m)
        colors = np.asarray(colors_rgb)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"points_xyz_m must be (N, 3), got shape {points.shape}")
        if colors.shape != points.shape:
            raise ValueError(f"colors_rgb must be {points.shape}, got shape {colors.shape}")
        if colors.dtype != np.uint8:
            raise ValueError(f"colors_rgb must be uint8, got {colors.dtype}")
        if points.shape[0] >= _NO_POINT:
            raise ValueError(f"at most {_NO_POINT - 1} points per batch, got {points.shape[0]}")

        if row_stride is not None and not (int(row_stride) == row_stride and row_stride >= 1):
            raise ValueError(f"row_stride must be a positive integer, got {row_stride}")

        keys = self.voxel_keys(points)
        # Drop points whose voxel an earlier point (the previous one, or the one a row earlier)
        # already has: always safe, and it removes most duplicates of an image in linear time.
        if keys.size > 1:
            unseen = np.ones(keys.size, dtype=bool)
            np.not_equal(keys[1:], keys[:-1], out=unseen[1:])
            stride = int(row_stride) if row_stride is not None else 0
            # (The pixel above, and the two diagonally above: 12 % fewer keys than above only.)
            for lag in (stride, stride - 1, stride + 1) if stride > 2 else ():
                if 1 < lag < keys.size:
                    unseen[lag:] &= keys[lag:] != keys[:-lag]
            first = np.flatnonzero(unseen)
            keys = keys[first]
        else:
            first = np.arange(keys.size)
        first_point = self._place(keys)

        new_keys = keys[first_point]
        ijk = np.stack(
            [
                (new_keys >> (2 * _BITS)) & _AXIS_MASK,
                (new_keys >> _BITS) & _AXIS_MASK,
                new_keys & _AXIS_MASK,
            ],
            axis=1,
        )
        chunk_points = (((ijk - _BIAS) + 0.5) * self.voxel_size_m).astype(np.float32)
        chunk_colors = np.ascontiguousarray(colors[first[first_point]])
        chunk_points.flags.writeable = False
        chunk_colors.flags.writeable = False
        chunk = CloudChunk(len(self._chunks), chunk_points, chunk_colors)
        self._chunks.append(chunk)
        return chunk

    def _place(self, keys: np.ndarray) -> np.ndarray:
        """Find every key, inserting those not yet in the table.

        Args:
            keys: (M,) int64 non-negative packed keys, duplicates allowed.
        Returns:
            (K,) intp sorted indices into ``keys`` of the first occurrence of each new key.
        """
        self._reserve(self._count + keys.size)
        table, scratch = self._table, self._scratch
        mask = table.size - 1
        pending = np.arange(keys.size)
        pk = keys
        ps = self._hash(keys)
        firsts = []
        while pending.size:
            cur = table[ps]
            empty = cur == _EMPTY
            if empty.any():
                # All keys that see an empty slot compete for it: the smallest point index wins
                # (through the scratch array, restored right after) and writes its key. Copies of
                # that key are then done (the winner is the new voxel's first point); other keys
                # find the slot taken and probe on.
                e_idx, e_slot = pending[empty], ps[empty]
                np.minimum.at(scratch, e_slot, e_idx.astype(np.int32))
                winner = scratch[e_slot]
                scratch[e_slot] = _NO_POINT
                landed = keys[winner]
                table[e_slot] = landed
                firsts.append(e_idx[winner == e_idx])
                cur[empty] = landed
            # Keys that found themselves (before, or just now) are done; the rest probe on.
            move = cur != pk
            pending = pending[move]
            ps = (ps[move] + 1) & mask
            pk = pk[move]
        if not firsts:
            return np.zeros(0, dtype=np.intp)
        # Each probing round's winners come in index order, so a stable (merging) sort is cheap.
        first = np.sort(np.concatenate(firsts), kind="stable")
        self._count += first.size
        return first

    def _hash(self, keys: np.ndarray) -> np.ndarray:
        """(M,) intp home slots: the top bits of the splitmix64 finaliser of each key.

        (Plain multiplicative hashing maps the lattice of voxel keys on a wall or floor onto a lattice
        of slots, which makes long probe runs; a full avalanche mixer does not.)
        """
        x = keys.view(np.uint64) ^ (keys.view(np.uint64) >> np.uint64(30))
        x *= _MIX1
        x ^= x >> np.uint64(27)
        x *= _MIX2
        x ^= x >> np.uint64(31)
        x >>= np.uint64(64 - self._table_bits)
        return x.astype(np.intp)

    def _reserve(self, count: int) -> None:
        """Grow the table (doubling, then rehashing) so ``count`` keys fill at most half of it."""
        bits = self._table_bits
        while count > (1 << bits) // 2:
            bits += 1
        if bits == self._table_bits:
            return
        old = self._table[self._table != _EMPTY]
        self._table_bits = bits
        self._table = np.full(1 << bits, _EMPTY, dtype=np.int64)
        self._scratch = np.full(1 << bits, _NO_POINT, dtype=np.int32)
        self._count = 0
        if old.size:
            self._place(old)
