"""OraclePolicy: the privileged reference — the target's best executable ground-truth grasp."""

from __future__ import annotations

from typing import Any

import numpy as np


class OraclePolicy:
    """Reads ground truth from the env at ``reset`` (privileged), answers with the target's
    best ground-truth grasp whose fingers have room to come down, as an image rectangle (or a
    6-DoF pose when the env's ``action_mode`` is ``"pose"``)."""

    name = "oracle"
    privileged = True  # reads ground truth; reports compare others with a fair reference

    def __init__(self) -> None:
        self._env: Any = None

    def reset(self, env: Any) -> None:
        self._env = env.unwrapped

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        if self._env is None:
            raise RuntimeError("OraclePolicy.act called before reset(env)")
        candidates = self._env.grasp_candidates()
        if not candidates:
            # No executable label: aim at the target's centre with a default rectangle.
            target = self._env.scene.instance(self._env.target_instance)
            pixel, _ = self._env.camera.project(self._env.data.xpos[target.body_id])
            height, width = self._env.image_size
            x = float(np.clip(pixel[0, 0], 0, width - 1))
            y = float(np.clip(pixel[0, 1], 0, height - 1))
            return np.array([x, y, 0.0, 30.0, 10.0], dtype=np.float32)
        best = candidates[0]
        if self._env.action_mode == "pose":
            from lgrasp_env.scene.object_placement import matrix_to_quat

            pose = best.lifted.pose
            return np.array(
                [*pose[:3, 3], *matrix_to_quat(pose[:3, :3]), best.label.opening], dtype=np.float32
            )
        return best.rectangle.to_action()
