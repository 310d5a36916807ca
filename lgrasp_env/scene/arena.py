"""The tabletop arena: floor, table, lights and the overhead RGB-D camera, added to an MjSpec."""

from __future__ import annotations

import math

from lgrasp_env.scene.arena_config import ArenaConfig

CAMERA_NAME = "overhead"
TABLE_GEOM = "table"
FLOOR_GEOM = "floor"
LIGHT_NAMES = ("key_light", "fill_light")
# Table looks the env can switch between at reset when appearance randomisation is on.
# The first is the default (a light grey laminate).
TABLE_MATERIALS = (
    ("table_grey", (0.62, 0.62, 0.60, 1.0), None),
    ("table_wood", (1.0, 1.0, 1.0, 1.0), ("gradient", (0.55, 0.38, 0.22), (0.72, 0.52, 0.32))),
    ("table_check", (1.0, 1.0, 1.0, 1.0), ("checker", (0.82, 0.82, 0.82), (0.7, 0.7, 0.72))),
    ("table_dark", (0.32, 0.33, 0.36, 1.0), None),
    ("table_white", (0.93, 0.93, 0.92, 1.0), None),
)


def add_arena(spec, config: ArenaConfig) -> None:
    """Add floor, table, lights and camera to ``spec`` (whose robot base sits at the origin)."""
    import mujoco

    spec.visual.global_.offwidth = max(640, config.image_size[1])
    spec.visual.global_.offheight = max(480, config.image_size[0])
    spec.visual.quality.shadowsize = 1024  # software GL: shadow maps dominate render time
    spec.visual.headlight.ambient = [0.2, 0.2, 0.2]
    spec.visual.headlight.diffuse = [0.15, 0.15, 0.15]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]

    for name, rgba, texture in TABLE_MATERIALS:
        material = spec.add_material(name=name, rgba=list(rgba))
        if texture is not None:
            builtin, rgb1, rgb2 = texture
            spec.add_texture(
                name=f"{name}_tex",
                type=mujoco.mjtTexture.mjTEXTURE_2D,
                builtin=getattr(mujoco.mjtBuiltin, f"mjBUILTIN_{builtin.upper()}"),
                rgb1=list(rgb1),
                rgb2=list(rgb2),
                width=256,
                height=256,
            )
            material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"{name}_tex"
            material.texrepeat = [4, 4]
    spec.add_material(name="floor_mat", rgba=[0.45, 0.47, 0.5, 1.0])
    spec.add_material(name="leg_mat", rgba=[0.25, 0.25, 0.27, 1.0])

    world = spec.worldbody
    world.add_geom(
        name=FLOOR_GEOM,
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[3, 3, 0.05],
        pos=[0, 0, -config.table_height],
        material="floor_mat",
    )
    hx, hy, hz = config.table_half_size
    cx, cy = config.table_center_xy
    world.add_geom(
        name=TABLE_GEOM,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hx, hy, hz],
        pos=[cx, cy, -hz],
        material=TABLE_MATERIALS[0][0],
        friction=[1.0, 0.01, 0.0001],
        condim=4,
    )
    leg_half = (config.table_height - 2 * hz) / 2
    for sx in (-1, 1):
        for sy in (-1, 1):
            world.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[0.03, 0.03, leg_half],
                pos=[cx + sx * (hx - 0.05), cy + sy * (hy - 0.05), -2 * hz - leg_half],
                material="leg_mat",
                contype=0,
                conaffinity=0,
            )

    wx, wy = config.workspace_center
    world.add_light(
        name=LIGHT_NAMES[0],
        # From beyond the workspace, so the parked arm's shadow falls behind the robot.
        pos=[wx + 0.45, wy + 0.3, 1.4],
        dir=[-0.35, -0.2, -1.0],
        diffuse=[0.45, 0.45, 0.45],
        specular=[0.1, 0.1, 0.1],
        castshadow=True,
        cutoff=60,
    )
    world.add_light(
        name=LIGHT_NAMES[1],
        pos=[wx + 0.3, wy - 0.5, 1.2],
        dir=[-0.2, 0.4, -1.0],
        diffuse=[0.2, 0.2, 0.2],
        specular=[0.0, 0.0, 0.0],
        castshadow=False,
        cutoff=70,
    )
    # Looking straight down with the robot at the bottom of the image: camera x = world -y,
    # camera y (image up) = world +x.
    half = math.sqrt(0.5)
    world.add_camera(
        name=CAMERA_NAME,
        pos=[wx, wy, config.camera_height],
        quat=[half, 0.0, 0.0, -half],
        fovy=config.camera_fovy_deg,
    )
