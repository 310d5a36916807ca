"""VisualMeshRays: ``mj_ray`` on a model whose visual meshes are placeholders, as if it held them.

A ray is cast on the model itself (placeholders collapsed to a point, so never hit), then on
each real visual mesh whose bounding sphere it can reach, in a one-mesh model whose geom is
put at the model's geom pose; the nearest hit wins, ties to the lower geom id as in
``mj_ray``. Each per-mesh cast runs MuJoCo's own ray-mesh test on the same mesh data and pose,
so distances are the ones the full model gives. Only objects near the ray are loaded (a
small LRU of one-mesh models, ~4 MB each for a scanned object).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence

import numpy as np

from lgrasp_env.scene.deferred_meshes import DeferredMesh, single_mesh_model
from lgrasp_env.scene.one_time_compile import release_free_heap

DEFAULT_CAPACITY = 8  # one-mesh models kept: a cluttered scene's objects
_CULL_BLOCK = 256  # rays per bounding-sphere test


class VisualMeshRays:
    """Ray casts that see ``meshes`` (a shared builder's ``deferred_meshes``)."""

    def __init__(self, meshes: Sequence[DeferredMesh], capacity: int = DEFAULT_CAPACITY):
        if capacity < 1:
            raise ValueError(f"VisualMeshRays.capacity must be >= 1, got {capacity}")
        self.meshes = tuple(meshes)
        self.capacity = capacity
        self._geoms = np.array([m.geom for m in self.meshes], dtype=np.int64)
        self._loaded: OrderedDict[int, tuple[object, object]] = OrderedDict()
        self._bounds_of: tuple[object, tuple[np.ndarray, ...]] | None = None

    def cast(self, model, data, start: np.ndarray, direction: np.ndarray) -> tuple[float, int]:
        """``mj_ray(model, data, start, direction, None, 1, -1)``'s (distance, geom id) as the
        model with its real visual meshes would give it (-1, -1 for no hit)."""
        distances, geoms = self.cast_many(model, data, np.asarray(start)[None], direction)
        return float(distances[0]), int(geoms[0])

    def cast_many(
        self, model, data, starts: np.ndarray, direction: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``cast`` from each row of ``starts`` (K, 3) along one direction: (K,) distances and
        geom ids. A bounding-sphere test per (ray, mesh), then MuJoCo per ray."""
        import mujoco

        starts = np.asarray(starts, dtype=np.float64)
        direction = np.asarray(direction, dtype=np.float64)
        # Culled in blocks: a whole scene's rays at once would make (K, meshes, 3) temporaries
        # of megabytes, which glibc then keeps as heap.
        rows_of, cols_of = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
        for at in range(0, len(starts), _CULL_BLOCK):
            block = self._candidates(model, data, starts[at : at + _CULL_BLOCK], direction)
            block_rows, block_cols = np.nonzero(block)
            rows_of.append(block_rows + at)
            cols_of.append(block_cols)
        rows, cols = np.concatenate(rows_of), np.concatenate(cols_of)
        # Each mesh a ray may hit: loaded once per call and put at the model's geom pose.
        posed = {}
        for i in np.unique(cols).tolist():
            mesh = self.meshes[i]
            single, single_data = self._one_mesh(mesh)
            single_data.geom_xpos[0] = data.geom_xpos[mesh.geom]
            single_data.geom_xmat[0] = data.geom_xmat[mesh.geom]
            posed[i] = (single, single_data, mesh.geom)
        distances = np.empty(len(starts))
        hits = np.empty(len(starts), dtype=np.int64)
        geom = np.array([-1], dtype=np.int32)
        for k, start in enumerate(starts):
            distances[k] = mujoco.mj_ray(model, data, start, direction, None, 1, -1, geom)
            hits[k] = geom[0]
        for k, i in zip(rows.tolist(), cols.tolist(), strict=True):
            single, single_data, mesh_geom = posed[i]
            distance = mujoco.mj_ray(single, single_data, starts[k], direction, None, 1, -1, geom)
            if distance < 0:
                continue
            best, best_geom = distances[k], hits[k]
            if best < 0 or distance < best or (distance == best and mesh_geom < best_geom):
                distances[k], hits[k] = distance, mesh_geom
        return distances, hits

    def _candidates(self, model, data, starts: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """(K, meshes): whether ray k may hit mesh i. False only where the ray (a half-line)
        certainly misses the geom's bounding sphere, or mj_ray skips the geom as fully
        transparent."""
        visible, radius, radius2 = self._bounds(model)
        offset = data.geom_xpos[self._geoms][None, :, :] - starts[:, None, :]
        unit = direction / math.sqrt(float(direction @ direction))
        along = offset @ unit
        closest = offset - np.maximum(along, 0.0)[..., None] * unit
        reach = np.einsum("kij,kij->ki", closest, closest) <= radius2
        return visible & (along >= -radius) & reach

    def _bounds(self, model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per mesh: seen by mj_ray (not fully transparent), culling radius and its square."""
        if self._bounds_of is None or self._bounds_of[0] is not model:
            geoms = self._geoms
            material = model.geom_matid[geoms]
            alpha = np.where(
                material >= 0,
                model.mat_rgba[np.maximum(material, 0), 3],
                model.geom_rgba[geoms, 3],
            )
            radius = model.geom_rbound[geoms] * (1 + 1e-6) + 1e-9  # generous: culling only
            self._bounds_of = (model, (alpha != 0, radius, radius * radius))
        return self._bounds_of[1]

    def _one_mesh(self, mesh: DeferredMesh):
        import mujoco

        entry = self._loaded.get(mesh.index)
        if entry is None:
            single = single_mesh_model(mesh.path, mesh.index)
            entry = (single, mujoco.MjData(single))
            self._loaded[mesh.index] = entry
            if len(self._loaded) > self.capacity:
                while len(self._loaded) > self.capacity:
                    self._loaded.popitem(last=False)
                # Freed 3-5 MB models would otherwise stay resident as heap holes.
                release_free_heap()
        else:
            self._loaded.move_to_end(mesh.index)
        return entry
