"""Offscreen rendering of the scene: RGB and depth from one pass, segmentation on demand.

Uses MuJoCo's public GL API directly (``GLContext``, ``MjrContext``, ``mjr_readPixels``) so
colour and depth come from the same draw, which halves the cost of an observation.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lgrasp_env.scene.deferred_meshes import DeferredMesh, upload_deferred_meshes
from lgrasp_env.scene.deferred_textures import DeferredTexture, upload_deferred_textures

# Visible geom groups: 0-2 (visual); 3 = collision hulls, 4-5 = sites and markers are hidden.
VISIBLE_GROUPS = (1, 1, 1, 0, 0, 0)


# Besides maxgeom, an MjvScene's buffers are sized by the model's skins and flexes only.
SCENE_SIZES = ("nskin", "nflex")
# What mjr_uploadMesh reads of a mesh: (array, address field, count field).
MESH_ROWS = (
    ("mesh_vert", "mesh_vertadr", "mesh_vertnum"),
    ("mesh_normal", "mesh_normaladr", "mesh_normalnum"),
    ("mesh_texcoord", "mesh_texcoordadr", "mesh_texcoordnum"),
    ("mesh_face", "mesh_faceadr", "mesh_facenum"),
    ("mesh_facenormal", "mesh_faceadr", "mesh_facenum"),
    ("mesh_facetexcoord", "mesh_faceadr", "mesh_facenum"),
)
TEXTURE_FIELDS = ("tex_type", "tex_colorspace", "tex_width", "tex_height", "tex_nchannel")


def _rows(model, name: str, address: int, count: int) -> np.ndarray:
    return getattr(model, name)[address : address + count] if count > 0 else np.empty(0)


def _graph(model, mesh: int) -> np.ndarray:
    """The mesh's convex-hull graph: numvert, numface, then 3 numvert + 6 numface ints."""
    address = int(model.mesh_graphadr[mesh])
    if address < 0:
        return np.empty(0)
    numvert, numface = (int(v) for v in model.mesh_graph[address : address + 2])
    return model.mesh_graph[address : address + 2 + 3 * numvert + 6 * numface]


def same_mesh(previous, model, mesh: int) -> bool:
    """Whether mesh ``mesh`` holds the same data in both models (all mjr_uploadMesh reads)."""
    for name, address, count in MESH_ROWS:
        n0, n1 = int(getattr(previous, count)[mesh]), int(getattr(model, count)[mesh])
        a0, a1 = int(getattr(previous, address)[mesh]), int(getattr(model, address)[mesh])
        if n0 != n1 or not np.array_equal(
            _rows(previous, name, a0, n0), _rows(model, name, a1, n1)
        ):
            return False
    return bool(np.array_equal(_graph(previous, mesh), _graph(model, mesh)))


def _texels(model, texture: int) -> np.ndarray:
    end = model.tex_adr[texture + 1] if texture + 1 < model.ntex else model.ntexdata
    return model.tex_data[int(model.tex_adr[texture]) : int(end)]


def same_texture(previous, model, texture: int) -> bool:
    """Whether texture ``texture`` has the same type, size and texels in both models."""
    if any(getattr(previous, f)[texture] != getattr(model, f)[texture] for f in TEXTURE_FIELDS):
        return False
    return bool(np.array_equal(_texels(previous, texture), _texels(model, texture)))


class SceneRenderer:
    """One offscreen GL context for one model, at a fixed image size."""

    def __init__(
        self,
        model,
        height: int,
        width: int,
        max_geom: int = 2000,
        deferred_textures: Sequence[DeferredTexture] = (),
        deferred_meshes: Sequence[DeferredMesh] = (),
    ):
        """``deferred_textures`` / ``deferred_meshes``: ``model``'s placeholder textures and
        visual meshes with their real files (a shared ``SceneBuilder``'s fields of those
        names), uploaded whenever a GL context is made for ``model``."""
        import mujoco

        self.height, self.width = height, width
        self._max_geom = max_geom
        self._deferred = (model, tuple(deferred_textures), tuple(deferred_meshes))
        # The offscreen buffer is the model's offwidth x offheight (MuJoCo's default 640x480).
        self._gl_size = (
            max(width, int(model.vis.global_.offwidth)),
            max(height, int(model.vis.global_.offheight)),
        )
        self._gl = mujoco.GLContext(*self._gl_size)
        self._context = None
        self.model = model
        self.use_model(model)
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = VISIBLE_GROUPS
        self._option.sitegroup[:] = 0
        self._perturb = mujoco.MjvPerturb()
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.empty((height, width, 3), dtype=np.uint8)
        self._depth = np.empty((height, width), dtype=np.float32)

    def use_model(self, model, fixed_assets: tuple[int, int] | None = None) -> None:
        """Draw ``model`` from now on (for envs that compile a model per episode).

        ``fixed_assets = (meshes, textures)``: the first that many are the same as in the
        current model and the asset counts match, so only the rest are re-uploaded into the
        existing GL context; otherwise a new context uploads everything.
        """
        import mujoco

        previous, self.model = self.model if self._context is not None else None, model
        self._gl.make_current()
        same_layout = previous is not None and all(
            getattr(previous, n) == getattr(model, n) for n in ("nmesh", "ntex", "nhfield", "nskin")
        )
        if fixed_assets is not None and same_layout:
            # A slot holding the same data as before (placeholders, mostly) is already there.
            for mesh in range(fixed_assets[0], model.nmesh):
                if not same_mesh(previous, model, mesh):
                    mujoco.mjr_uploadMesh(model, self._context, mesh)
            for texture in range(fixed_assets[1], model.ntex):
                if not same_texture(previous, model, texture):
                    mujoco.mjr_uploadTexture(model, self._context, texture)
            if any(getattr(previous, n) or getattr(model, n) for n in SCENE_SIZES):
                self._scene = mujoco.MjvScene(model, maxgeom=self._max_geom)
            return
        if self._context is not None:
            self._context.free()
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        if model is self._deferred[0]:
            upload_deferred_textures(model, self._context, self._deferred[1])
            upload_deferred_meshes(model, self._context, self._deferred[2])
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._scene = mujoco.MjvScene(model, maxgeom=self._max_geom)

    def _draw(self, data, camera, rect=None, shadows: bool = True) -> None:
        """Render ``camera``'s view into ``rect`` (default: the observation's) of the buffer."""
        import mujoco

        self._gl.make_current()
        mujoco.mjv_updateScene(
            self.model,
            data,
            self._option,
            self._perturb,
            camera,
            mujoco.mjtCatBit.mjCAT_ALL,
            self._scene,
        )
        shadow = mujoco.mjtRndFlag.mjRND_SHADOW
        had_shadows = self._scene.flags[shadow]
        self._scene.flags[shadow] = had_shadows and shadows
        try:
            mujoco.mjr_render(rect or self._rect, self._scene, self._context)
        finally:
            self._scene.flags[shadow] = had_shadows

    @staticmethod
    def _fixed_camera(model, name: str):
        import mujoco

        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        camera.fixedcamid = model.camera(name).id
        return camera

    def rgbd(self, data, camera: str) -> tuple[np.ndarray, np.ndarray]:
        """(rgb uint8 H×W×3, depth float32 H×W in metres along the optical axis)."""
        import mujoco

        self._draw(data, self._fixed_camera(self.model, camera))
        mujoco.mjr_readPixels(self._rgb, self._depth, self._rect, self._context)
        # OpenGL's origin is bottom-left: flip so row 0 is the top of the image.
        rgb = np.flipud(self._rgb).copy()
        z_buffer = np.flipud(self._depth)
        extent = self.model.stat.extent
        near = self.model.vis.map.znear * extent
        far = self.model.vis.map.zfar * extent
        depth = (near / (1.0 - z_buffer * (1.0 - near / far))).astype(np.float32)
        return rgb, depth

    def segmentation(self, data, camera: str) -> np.ndarray:
        """Body id per pixel (-1 where no geom is seen)."""
        import mujoco

        self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        try:
            self._draw(data, self._fixed_camera(self.model, camera))
            mujoco.mjr_readPixels(self._rgb, None, self._rect, self._context)
        finally:
            self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = False
            self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = False
        pixels = np.flipud(self._rgb).astype(np.int64)
        segid = pixels[..., 0] + pixels[..., 1] * 256 + pixels[..., 2] * 256**2 - 1
        body = np.full(segid.shape, -1, dtype=np.int32)
        valid = (segid >= 0) & (segid < self._scene.ngeom)
        geom_types = np.array([self._scene.geoms[i].objtype for i in range(self._scene.ngeom)])
        geom_ids = np.array([self._scene.geoms[i].objid for i in range(self._scene.ngeom)])
        is_geom = np.zeros(segid.shape, dtype=bool)
        is_geom[valid] = geom_types[segid[valid]] == int(mujoco.mjtObj.mjOBJ_GEOM)
        body[is_geom] = self.model.geom_bodyid[geom_ids[segid[is_geom]]]
        return body

    def third_person(
        self,
        data,
        size: tuple[int, int] = (480, 480),
        distance: float = 1.9,
        azimuth: float = 145.0,
    ) -> np.ndarray:
        """A free-camera view of the whole robot and table, ``size`` = (height, width).

        Drawn into the corner of the offscreen buffer (at least 640×480), so it may be
        larger than the observation."""
        import mujoco

        height, width = size
        if height > self._gl_size[1] or width > self._gl_size[0]:
            raise ValueError(
                f"third-person size {size} exceeds the offscreen buffer "
                f"{self._gl_size[1]}x{self._gl_size[0]} (height x width)"
            )
        camera = mujoco.MjvCamera()
        camera.lookat[:] = [0.3, 0.0, 0.3]
        camera.distance, camera.azimuth, camera.elevation = distance, azimuth, -25.0
        rect = mujoco.MjrRect(0, 0, width, height)
        # Shadows triple the cost of a frame under software GL (0.28 vs 0.10 s at 480x480);
        # this view is for people, so it goes without them. Observations keep theirs.
        self._draw(data, camera, rect, shadows=False)
        pixels = np.empty((height, width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(pixels, None, rect, self._context)
        return np.flipud(pixels).copy()

    def close(self) -> None:
        """Free the GL resources, in this renderer's own context: freeing an ``MjrContext``
        while another env's GL context is current deletes *that* context's textures and
        framebuffers (a dropped env's renderer used to break the next env's images)."""
        if getattr(self, "_gl", None) is None:
            return
        self._gl.make_current()
        if self._context is not None:
            self._context.free()
            self._context = None
        self._gl.free()
        self._gl = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001  (interpreter shutdown: GL may already be gone)
            pass
