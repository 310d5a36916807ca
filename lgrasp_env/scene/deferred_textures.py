"""Object textures that only the renderer holds: a 1×1 placeholder in the model, the image in GL.

Physics never reads texels, yet a model compiled with the scanned set's 23 textures of 1024²
carries 67 MB of them, decoded a second time while it compiles, next to the GL context's own
copy (with mipmaps). The shared model therefore gets a 1×1 placeholder per object texture,
and the renderer uploads each image into its GL context from a throwaway model that holds
that one texture at the same index (a binary copy in the cache after the first time), freed
right after. The GL texture is the one
``MjrContext`` would have made from the full model (same decode, same ``mjr_uploadTexture``),
so observations stay bit-identical.

A consequence for users: a renderer of their own built on ``env.unwrapped.builder.model``
(``mujoco.Renderer``) draws those objects untextured; ``SceneRenderer`` with the builder's
``deferred_textures`` draws them as the env does.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from lgrasp_env.objects.texture_loading import add_texture
from lgrasp_env.scene.compiled_model_cache import binary_path, cached_model, file_digest
from lgrasp_env.scene.one_time_compile import compile_without_asset_cache, release_free_heap

PLACEHOLDER_RGB = b"\xff\xff\xff"  # white: the material's colour shows through untextured


@dataclass(frozen=True)
class DeferredTexture:
    """Texture ``index`` of a model is a placeholder for the image at ``path``."""

    index: int
    path: Path
    max_side: int | None = None  # the env's ``max_texture_size``

    def __post_init__(self) -> None:
        if self.index < 0:
            raise ValueError(f"DeferredTexture.index must be >= 0, got {self.index}")


def add_placeholder_texture(spec, name: str) -> None:
    """Add a 1×1 RGB texture ``name`` to ``spec`` (a ``mujoco.MjSpec``)."""
    import mujoco

    texture = spec.add_texture(
        name=name, type=mujoco.mjtTexture.mjTEXTURE_2D, width=1, height=1, nchannel=3
    )
    texture.data = PLACEHOLDER_RGB


def single_texture_model(texture: DeferredTexture):
    """A model whose texture ``texture.index`` is the image (placeholders before it): loaded
    from a binary copy in the cache when one exists, else compiled (the PNG decoded) and
    saved (``compiled_model_cache``)."""
    side = "full"
    if texture.max_side is not None:  # reduced by Pillow before MuJoCo sees it
        import PIL

        side = f"max{texture.max_side}-pil{PIL.__version__}"
    stem = f"{file_digest(texture.path)}-{side}-at{texture.index}"
    return cached_model(binary_path("textures", stem), lambda: _compile_single_texture(texture))


def _compile_single_texture(texture: DeferredTexture):
    import mujoco

    spec = mujoco.MjSpec()
    for i in range(texture.index):
        add_placeholder_texture(spec, f"before_{i}")
    add_texture(spec, "image", Path(texture.path), texture.max_side)
    return compile_without_asset_cache(spec)


def upload_deferred_textures(model, context, textures: Sequence[DeferredTexture]) -> None:
    """Upload each texture's image into ``context`` (an ``MjrContext`` of ``model`` whose GL
    context is current), one image in memory at a time."""
    import mujoco

    for texture in textures:
        if texture.index >= model.ntex:
            raise ValueError(
                f"deferred texture index {texture.index} out of range: the model has "
                f"{model.ntex} textures (valid 0..{model.ntex - 1})"
            )
        image = single_texture_model(texture)
        mujoco.mjr_uploadTexture(image, context, texture.index)
        del image
    if textures:
        release_free_heap()
