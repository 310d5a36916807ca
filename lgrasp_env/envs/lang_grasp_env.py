"""LangGraspEnv: the shared Gymnasium environment behind both registered ids."""

from __future__ import annotations

import string
import time
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lgrasp_env.camera_model import CameraModel
from lgrasp_env.control.executor_config import ExecutorConfig
from lgrasp_env.envs import env_arguments as env_args
from lgrasp_env.envs import episode_builder as episodes
from lgrasp_env.envs import episode_info
from lgrasp_env.envs import target_override as override
from lgrasp_env.envs.grasp_action import (
    ACTION_MODES,
    action_space,
    invalid_reason,
    parse_action,
    scene_top,
)
from lgrasp_env.envs.grasp_verdict import Verdict, finite_state, judge, pad_contacts
from lgrasp_env.envs.object_pool_index import ObjectPoolIndex
from lgrasp_env.envs.randomization import (
    NominalAppearance,
    RandomizationConfig,
    apply_randomization,
)
from lgrasp_env.envs.shake_verdict import shake_and_judge
from lgrasp_env.exceptions import SceneError, UnknownNameError
from lgrasp_env.grasp_aim import aimed_instance
from lgrasp_env.grasp_candidates import MIN_SIDE_GAP, GraspCandidate, scene_candidates
from lgrasp_env.mujoco_warnings import route_mujoco_warnings
from lgrasp_env.objects.object_model import without_grasps_wider_than
from lgrasp_env.objects.object_set import ObjectSet, load_object_set
from lgrasp_env.robots import robotiq_2f85_constants as f85
from lgrasp_env.scene.arena import CAMERA_NAME
from lgrasp_env.scene.arena_config import ArenaConfig
from lgrasp_env.scene.scene_builder import CompiledScene, SceneBuilder

INSTRUCTION_CHARSET = string.ascii_letters + string.digits + " ,.?!'-&/()"
DISC_DRAWS = 30  # object draws laid out with the layout's own footprints first
HULL_DRAWS = 30  # then with convex footprints, before reset gives up (SceneError)


class LangGraspEnv(gym.Env):
    """Language-conditioned top-down grasping; see the registered subclasses' docstrings."""

    metadata = {"render_modes": ["rgb_array", "rgb_array_list"], "render_fps": 25}
    # Third-person frames (height, width): the whole arm and table, readable in a video.
    render_size: tuple[int, int] = (480, 480)
    last_render_seconds: float = 0.0  # wall time of the last render() call

    def __init__(
        self,
        scene_kind: Literal["single", "cluttered"],
        object_set: str | ObjectSet = "primitives",
        object_split: str = "all",
        object_root: str | None = None,
        image_size: int | tuple[int, int] = 224,
        render_mode: str | None = None,
        action_mode: str = "rectangle",
        randomize: bool | RandomizationConfig = False,
        num_objects: tuple[int, int] = (4, 8),
        max_attempts: int = 1,
        executor: ExecutorConfig | None = None,
        report_timings: bool = False,
        layout: str = "sparse",
        verdict: str = "standard",
        max_texture_size: int | None = None,
    ):
        route_mujoco_warnings()  # not into ./MUJOCO_LOG.TXT and stdout
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise UnknownNameError("render_mode", str(render_mode), self.metadata["render_modes"])
        if action_mode not in ACTION_MODES:
            raise UnknownNameError("action_mode", action_mode, ACTION_MODES)
        if layout not in episodes.LAYOUTS:
            raise UnknownNameError("layout", str(layout), episodes.LAYOUTS)
        # sparse: the -v0 scenes; packed: convex footprints kept apart, which pack elongated
        # household objects as densely as a person would set them down (training data).
        self.layout = layout
        # standard: the -v0 verdict after the hold; shake: then a scripted shake, judged again.
        self.verdict = env_args.verdict_arg(verdict)
        self.scene_kind = scene_kind
        self.render_mode = render_mode
        self.action_mode = action_mode
        # Every argument checked before anything is built (errors name it and its range).
        self.max_attempts = env_args.max_attempts_arg(max_attempts)
        counts = env_args.num_objects_arg(num_objects)
        self.num_objects = (1, 1) if scene_kind == "single" else counts
        height, width = env_args.image_size_arg(image_size)
        self.arena = ArenaConfig(image_size=(height, width))
        self.randomization = env_args.randomize_arg(randomize)
        self.executor_config = env_args.executor_arg(executor)
        # Wall-clock timings make ``info`` differ between identical runs (and fail Gymnasium's
        # determinism check), so they are opt-in; everything else in ``info`` is a pure
        # function of the seed and the action.
        self.report_timings = env_args.report_timings_arg(report_timings)
        # Object textures capped to this side (memory; off by default: -v0 images unchanged).
        self.max_texture_size = env_args.max_texture_size_arg(max_texture_size)
        env_args.check_object_set(object_set, object_root)

        if isinstance(object_set, ObjectSet):
            self.object_set = object_set
        elif object_root is not None:
            self.object_set = load_object_set(object_set, root=object_root)
        else:
            self.object_set = load_object_set(object_set)
        self.object_split = object_split
        # Labels the open 2F-85 cannot straddle with MIN_SIDE_GAP to spare are dropped here,
        # for every object set, so the oracle's targets are executable.
        widest = f85.MAX_OPENING - 2 * MIN_SIDE_GAP
        self.object_pool = tuple(
            without_grasps_wider_than(o, widest) for o in self.object_set.select(object_split)
        )
        if not any(o.graspable for o in self.object_pool):
            raise SceneError(
                f"object split {object_split!r} of set {self.object_set.name!r} has no graspable "
                f"object ({len(self.object_pool)} objects, all clutter only)"
            )

        materialize = None
        if self.object_set.materialize is not None:
            build = self.object_set.materialize

            def materialize(obj):  # built on first use, with the same executability filter
                return without_grasps_wider_than(build(obj), widest)

        self.builder = SceneBuilder(
            self.arena, self.object_pool, materialize, max_texture_size=self.max_texture_size
        )
        self.observation_space = spaces.Dict(
            {
                "rgb": spaces.Box(0, 255, (height, width, 3), np.uint8),
                "depth": spaces.Box(0.0, 100.0, (height, width), np.float32),
                "instruction": spaces.Text(
                    max_length=256, min_length=1, charset=INSTRUCTION_CHARSET
                ),
                "intrinsics": spaces.Box(-1e5, 1e5, (3, 3), np.float64),
                "extrinsics": spaces.Box(-100.0, 100.0, (4, 4), np.float64),
            }
        )
        self.action_space = action_space(action_mode, height, width)
        self._scene_renderer: Any = None
        self.scene: CompiledScene | None = None
        self.data = None
        self._bound_model = None  # the model self.data belongs to
        self._done = True

    # -- helpers ---------------------------------------------------------------------------
    @property
    def image_size(self) -> tuple[int, int]:
        return self.arena.image_size

    def _bind_model(self, model) -> None:
        """Use ``model`` from now on: fresh MjData (the executor follows it), renderer assets."""
        import mujoco

        self.data = mujoco.MjData(model)
        self._bound_model = model
        if self._scene_renderer is not None:
            self._scene_renderer.use_model(model, self.builder.fixed_assets)

    def _object_pool_index(self) -> ObjectPoolIndex:
        """The pool's index, rebuilt only when ``object_pool`` is replaced (show_procedural)."""
        index = getattr(self, "_pool_index", None)
        if index is None or index.pool is not self.object_pool:
            index = self._pool_index = ObjectPoolIndex(self.object_pool)
        return index

    def _renderer(self):
        if self._scene_renderer is None:
            from lgrasp_env.scene.scene_renderer import SceneRenderer

            height, width = self.image_size
            self._scene_renderer = SceneRenderer(
                self.builder.model,
                height,
                width,
                deferred_textures=self.builder.deferred_textures,
                deferred_meshes=self.builder.deferred_meshes,
            )
        return self._scene_renderer

    # -- Gymnasium API ---------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        requested_target = override.check_options(options)
        rng = self.np_random
        self._timings = {}
        self._frames = []
        start = time.perf_counter()
        low, high = self.num_objects
        count = int(rng.integers(low, high + 1))
        model = self.builder.model
        if self.data is None:
            self._bind_model(model)
            self._nominal = NominalAppearance.read(model)
        # own_stream: the appearance from a child generator, so the scene is the nominal one.
        appearance_rng = rng.spawn(1)[0] if self.randomization.own_stream else rng
        self.randomization_draw = apply_randomization(
            model, self._nominal, self.randomization, appearance_rng
        )
        touching = 0.0 if self.scene_kind == "single" else 0.5
        for draw in range(DISC_DRAWS + HULL_DRAWS):
            pool_index = self._object_pool_index()
            if self.scene_kind == "single":
                graspable = pool_index.graspable
                objects = (graspable[int(rng.integers(len(graspable)))],)
            else:
                objects = episodes.choose_objects(self.object_pool, count, rng, pool_index)
            try:
                self.scene = self.builder.activate(objects, self.data)
                if self.scene.model is not self._bound_model:  # compiled for this episode
                    self._bind_model(self.scene.model)
                if not any(inst.model.graspable for inst in self.scene.instances[:1]):
                    # Built at first use, the drawn target kept no validated grasp.
                    raise SceneError(f"{objects[0].id} has no validated grasp")
                self.placements, settle_report = episodes.build_layout(
                    self.scene.model,
                    self.data,
                    self.scene,
                    self.arena,
                    rng,
                    touching,
                    layout=self.layout,
                    # Every scene the -v0 bounding discs can lay out is theirs; a draw
                    # sequence they cannot (big scanned objects) goes on with convex
                    # footprints instead of failing the episode.
                    footprints="hull" if draw >= DISC_DRAWS else None,
                )
                break
            except SceneError:
                if draw == DISC_DRAWS + HULL_DRAWS - 1:
                    raise
                # This draw does not fit: try a smaller scene (down to the minimum), then
                # other objects, all from the same generator.
                count = max(low, count - 1)
        self._timings["reset_physics_steps"] = settle_report.steps
        self._timings["reset_physics_cpu"] = settle_report.physics_cpu_s  # accepted layout's
        # Render once without an instruction to find targets whose grasps are executable.
        self.instruction = None
        self._render_for_candidates()
        candidates = [k for k, v in self.candidates.items() if any(c.clear for c in v)]
        candidates = (
            candidates or [k for k, v in self.candidates.items() if v] or list(self.candidates)
        )
        self.instruction = episodes.choose_target(self.data, self.scene, rng, candidates)
        self.target_instance = self.instruction.target_instance
        self.describe_seed = int(rng.integers(2**32))
        if requested_target is not None:  # same scene and draws, another object named
            self.instruction = override.override_instruction(
                self.data, self.scene, self.candidates, requested_target, self.describe_seed
            )
            self.target_instance = self.instruction.target_instance
        self.attempts = 0
        self._done = False
        self._reset_seconds = time.perf_counter() - start
        self._last_obs = self._observation_from_cache()
        return self._observation_from_cache(), episode_info.reset_info(self)

    def _render_for_candidates(self) -> None:
        import mujoco

        start, cpu_start = time.perf_counter(), time.process_time()
        mujoco.mj_forward(self.scene.model, self.data)
        height, width = self.image_size
        self.rgb, self.depth = self._renderer().rgbd(self.data, CAMERA_NAME)
        self.camera = CameraModel.from_mujoco(
            self.scene.model, self.data, CAMERA_NAME, width, height
        )
        self._timings["render"] = self._timings.get("render", 0.0) + time.perf_counter() - start
        self._timings["render_cpu"] = (
            self._timings.get("render_cpu", 0.0) + time.process_time() - cpu_start
        )
        self.candidates: dict[str, list[GraspCandidate]] = scene_candidates(
            self.scene.model,
            self.data,
            self.scene,
            self.camera,
            self.depth,
            self.executor_config.opening_margin,
        )

    def _observation_from_cache(self) -> dict[str, Any]:
        return {
            "rgb": self.rgb.copy(),
            "depth": self.depth.copy(),
            "instruction": self.instruction.text,
            "intrinsics": self.camera.intrinsics.copy(),
            "extrinsics": self.camera.camera_to_world.copy(),
        }

    def _executor(self):
        from lgrasp_env.control.grasp_executor import GraspExecutor
        from lgrasp_env.scene.arena import TABLE_GEOM

        if getattr(self, "_executor_data", None) is not self.data:
            self._grasp_executor = GraspExecutor(
                self.scene.model,
                self.data,
                self.builder.robot_model,
                TABLE_GEOM,
                self.executor_config,
            )
            self._executor_data = self.data
        if not hasattr(self, "_via_qpos"):
            from lgrasp_env.grasp_projection import top_down_pose
            from lgrasp_env.robots import kinova_gen3_constants as gen3

            seed = np.zeros(self.builder.robot_model.nq)
            seed[:7] = gen3.HOME_QPOS
            cx, cy = self.arena.workspace_center
            # Above the workspace centre, in the IK branch of the observe pose.
            target = top_down_pose(np.array([cx, cy, 0.3]), np.array([0.0, 1.0, 0.0]))
            self._via_qpos, _, _ = self._grasp_executor.ik.solve(target, seed, 300)
        return self._grasp_executor

    def step(self, action):
        if self._done:
            raise RuntimeError("the episode is over: call reset() before step()")
        # InvalidActionError before anything runs.
        lifted, parsed = parse_action(action, self.action_mode, self.depth, self.camera)
        self.attempts += 1
        self.slipped_in_shake = False
        start = time.perf_counter()
        model, data, cfg = self.scene.model, self.data, self.executor_config
        self._frames: list[np.ndarray] = []
        self._frame_counter = 0
        self._step_render_seconds = 0.0
        execution = None
        # Read before anything moves: what the action was aimed at, whatever happens next.
        aimed = aimed_instance(model, data, self.scene, lifted)
        invalid = invalid_reason(lifted, self.arena)
        if invalid is not None:
            verdict = Verdict(False, "invalid_grasp", None, 0.0)
        else:
            executor = self._executor()
            # Only rgb_array_list needs the motion; rgb_array renders when render() is called.
            recording = self.render_mode == "rgb_array_list"
            executor.on_control_step = self._grab_frame if recording else None
            start_heights = {
                i.instance: float(data.xpos[i.body_id][2]) for i in self.scene.instances
            }
            top = scene_top(self.depth, self.camera)
            pregrasp = max(
                cfg.pregrasp_height,
                top + cfg.pregrasp_clearance + f85.FINGERTIP_BELOW_TCP - float(lifted.pose[2, 3]),
            )
            held = {"after_close": False}

            def on_phase_end(phase: str) -> None:
                if phase == "close":
                    held["after_close"] = all(
                        pad_contacts(model, data, self.scene)[self.target_instance]
                    )

            execution = executor.execute(
                lifted.pose, lifted.opening, pregrasp, self._via_qpos, on_phase_end
            )
            if execution.failure is not None:
                verdict = Verdict(False, execution.failure, None, 0.0)
            elif not finite_state(data):
                verdict = Verdict(False, "physics_error", None, 0.0)
            else:
                verdict = judge(
                    model,
                    data,
                    self.scene,
                    self.target_instance,
                    start_heights,
                    held["after_close"],
                )
                if verdict.success and self.verdict == "shake":
                    verdict, self.slipped_in_shake = shake_and_judge(
                        executor, model, data, self.scene, self.target_instance, start_heights
                    )
        terminated = verdict.success or self.attempts >= self.max_attempts
        self._done = terminated
        info = episode_info.step_info(
            self, verdict, lifted, parsed, execution, invalid, time.perf_counter() - start, aimed
        )
        if not terminated:
            self._retreat()
        obs = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in self._last_obs.items()}
        return obs, float(verdict.success), terminated, False, info

    def _retreat(self) -> None:
        """Between attempts: open, drop whatever is held, return to the observe pose."""
        import mujoco

        from lgrasp_env.robots import kinova_gen3_constants as gen3

        executor = self._executor()
        executor._joint_move(np.asarray(gen3.OBSERVE_QPOS), f85.CTRL_OPEN, "retreat")
        executor.ik.set_q(self.data.qpos[: self.builder.robot_model.nq])
        episodes.settle(self.scene.model, self.data, self.scene)
        mujoco.mj_forward(self.scene.model, self.data)
        self._render_for_candidates()
        self._last_obs = self._observation_from_cache()

    def _grab_frame(self) -> None:
        self._frame_counter += 1
        if self._frame_counter % 2 == 0:
            start = time.perf_counter()
            self._frames.append(self._renderer().third_person(self.data, self.render_size))
            self._step_render_seconds += time.perf_counter() - start

    def render(self):
        """``rgb_array``: the current third-person view (rendered now, ``render_size``);
        ``rgb_array_list``: the frames of the last executed motion (25 fps), or the current
        view before any step. Seconds spent go to ``last_render_seconds``."""
        if self.render_mode is None or self.scene is None:
            return None
        start = time.perf_counter()
        if self.render_mode == "rgb_array_list" and getattr(self, "_frames", None):
            frames = list(self._frames)
        else:
            frame = self._renderer().third_person(self.data, self.render_size)
            frames = [frame] if self.render_mode == "rgb_array_list" else frame
        self.last_render_seconds = time.perf_counter() - start
        return frames

    # -- privileged ground truth (oracle, dataset generation) --------------------------------
    def grasp_candidates(self, instance: str | None = None) -> list[GraspCandidate]:
        """Executable ground-truth grasps of an instance (default: the target), best first."""
        return list(self.candidates.get(instance or self.target_instance, []))

    def describe_scene(self) -> list[dict[str, Any]]:
        """Per graspable object: a unique instruction and all its gt rectangles (pixels)."""
        return episode_info.describe_scene(self)

    def segmentation(self) -> np.ndarray:
        """Body id per pixel of the current observation (``info["objects"][i]["segmentation_id"]``)."""
        return self._renderer().segmentation(self.data, CAMERA_NAME)

    def close(self) -> None:
        if self._scene_renderer is not None:
            self._scene_renderer.close()
            self._scene_renderer = None
        super().close()
