"""Benchmark commands, each ``python -m benchmarks.<name>``, by what a user does with them.

- Running and reporting: ``run`` (the runner), ``report`` (summary table, CSV, chart, HTML),
  ``compare_runs`` (two runs agree episode by episode), ``reproducibility_check``,
  ``policy_server`` (policies in their own process over ZeroMQ).
- Data: ``make_dataset`` (Grasp-Anything / LGD layouts), ``add_instance_masks``,
  ``show_dataset``, ``show_procedural``.
- Models: ``score_models`` (the rectangle metric), ``model_speed`` (latency),
  ``models.training_speed``, ``models.show_predictions``.
- Env checks: ``episode_timing`` (episode against raw physics + render), ``procedural_timing``
  (against the pool size), ``check_resets``, ``render_cost``, ``episode_snapshot`` and
  ``episode_video`` (pictures and mp4 of episodes).

Packages hold what the commands share: ``running`` (episodes, records, workers behind
``run``), ``reporting`` (report sections, statistics), ``data`` (scene workers of the dataset
commands), ``models``.
"""
