"""``LangGrasp-Single-v0`` and ``LangGrasp-Single-v1``."""

from __future__ import annotations

from typing import Any

from lgrasp_env.envs.lang_grasp_env import LangGraspEnv


class SingleObjectEnv(LangGraspEnv):
    """Grasp the one object on the table that the instruction names.

    ## Description
    A Kinova Gen3 with a Robotiq 2F-85 stands at the near edge of a table. One object from
    the chosen object set rests in the workspace. An overhead RGB-D camera (224×224 by
    default, ~42° vertical field of view, 0.68 m above the table) sees the scene with the arm
    folded out of view. The policy reads the image and the instruction and answers with one
    grasp; the env executes it with mink differential IK (pregrasp above → descend → close →
    lift 0.20 m → hold 1 s) and reports the outcome.

    ## Observation Space
    ``Dict``: ``rgb`` uint8 (H, W, 3); ``depth`` float32 (H, W), metres along the optical
    axis; ``instruction`` Text; ``intrinsics`` (3, 3) OpenCV K; ``extrinsics`` (4, 4)
    camera-to-world in OpenCV axes (x right, y down, z forward). Row 0 is the top of the
    image; the robot is at the bottom edge; image-left is world +y.

    ## Action Space
    ``action_mode="rectangle"`` (default): ``Box(5)`` ``[x, y, angle, width, height]``, a
    grasp rectangle in pixels (``lgrasp_env.Grasp``): centre, closing-axis angle in radians
    (anticlockwise in the image), opening and jaw size. It is lifted to a top-down grasp with
    the depth image: the TCP goes half the height of what lies between the jaws below its top
    (at most 3.5 cm; never lower than 2.2 cm above the table) and the opening, clamped to
    85 mm, gets a 2 cm margin.
    ``action_mode="pose"``: ``Box(8)`` ``[x, y, z, qw, qx, qy, qz, opening]``, a world-frame TCP
    pose (approach along TCP +z, closing along TCP y). NaN/inf values, a non-positive
    opening or a centre outside the image raise ``InvalidActionError`` (a ``ValueError``).

    ## Rewards
    1.0 on success, else 0.0. One grasp per episode (``max_attempts=1``).

    ## Success
    After the hold, the target is at least 10 cm above its start, touches both finger pads,
    and no other object rose more than 5 cm. ``info["failure_reason"]`` is one of
    ``wrong_object``, ``missed``, ``slipped``, ``ik_unreachable``, ``collision``,
    ``invalid_grasp``, ``physics_error``, or None.
    With ``verdict="shake"`` (default ``"standard"``) a grasp that passes is then shaken
    through the arm and judged again: laterally, 2 cm peak across the closing axis at 1 Hz
    (2.5 cycles), then a twist of 10° peak about the vertical approach axis at 0.6 Hz
    (1.5 cycles), then 0.3 s still (``lgrasp_env.envs.shake_verdict``); a target lost in the
    shake is ``slipped`` and ``info["slipped_in_shake"]`` is True.

    ## Randomizations
    Object (uniform over the graspable objects of the split), resting pose (by its
    probability), yaw (uniform) and position (uniform in the 0.28 × 0.38 m workspace). With
    ``randomize=True`` also the table appearance, lights and a camera jitter (±1 cm, ±2°).
    The instruction template and referring expression are drawn from the same generator, so
    ``reset(seed=s)`` fixes the episode completely.
    ``reset(seed=s, options={"target": name})`` (an object id or instance of the scene that
    is graspable and can be named uniquely) builds the same scene with bit-identical images
    and names ``name`` instead (the prompt-swap grounding test);
    ``RandomizationConfig(own_stream=True)`` draws the appearance from its own generator so
    the scene stays that of the nominal episode.

    ## Arguments
    ``object_set`` ("primitives" | "scanned" | an ``ObjectSet``), ``object_split`` ("seen" |
    "unseen" | "all"), ``object_root`` (scanned-object root), ``image_size`` (int or (H, W)),
    ``render_mode`` (None | "rgb_array" | "rgb_array_list": a 480×480 third-person view;
    "rgb_array" renders it only when ``render()`` is called, so ``step`` costs the same as
    without rendering; the list mode records the executed motion at 25 fps during ``step``,
    timed in ``info["timings"]["render"]``, and ``render()`` returns those frames: with
    ``gymnasium.wrappers.RecordVideo`` call ``env.render()`` after ``step``), ``action_mode``,
    ``randomize`` (bool or ``RandomizationConfig``), ``max_attempts``, ``executor``
    (``ExecutorConfig``), ``report_timings`` (wall-clock timings in ``info["timings"]``, and the
    process CPU of the physics and the observation's render as ``physics_cpu``, ``render_cpu``;
    off by default so that ``info`` is bit-identical between runs, as Gymnasium's ``check_env``
    requires; the benchmark runner turns them on), ``layout`` ("sparse", the default:
    objects' bounding discs kept apart, at rest when every velocity component is below
    2 mm/s | "packed": their convex table footprints kept apart, at rest when every point
    moves slower than 2 mm/s; denser clutter, ~1.4x faster scanned Cluttered resets; the
    v1 ids' default), ``verdict`` ("standard" | "shake"), ``max_texture_size`` (None, the
    default: object textures as they are; an int side in px caps them with a box filter,
    which cuts a scanned env's memory at a small cost in RGB detail). Arguments are checked at
    construction: a bad one raises ``EnvArgumentError`` naming it and its valid range.

    ## Version History
    * v1: ``layout="packed"`` by default (convex footprints; at rest when every point of every
      object moves slower than 2 mm/s). Flat boxes that rock at ~0.03 rad/s, which v0 never
      accepts, now appear; other scenes for the same seed; cheaper resets on scanned objects
      (fewer rejected layouts). Everything else as v0.
    * v0: initial release (``layout="sparse"``).
    """

    def __init__(self, **kwargs: Any):
        kwargs.pop("scene_kind", None)
        kwargs.pop("num_objects", None)
        super().__init__(scene_kind="single", **kwargs)
