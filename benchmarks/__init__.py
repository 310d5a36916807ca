"""Benchmark commands, each ``python -m benchmarks.<name>``, by what a user does with them.

- Running and reporting: ``run`` (the runner), ``report`` (summary table, CSV, chart, HTML),
  ``compare_runs`` (two runs agree episode by episode), ``policy_server`` (policies in their
  own process over ZeroMQ), ``reporting.screenshot_report`` (the report page in Chromium).
- Data: ``make_dataset`` (Grasp-Anything / LGD layouts), ``add_instance_masks``,
  ``show_dataset``, ``show_procedural``.
- Models: ``score_models`` (the rectangle metric), ``model_speed`` (latency),
  ``models.training_speed``, ``models.show_predictions``, ``models.grounding_check`` (does
  the top-1 grasp land on the named object, and move when another object is named).
- Env checks: ``episode_timing`` (episode against raw physics + render), ``procedural_timing``
  (against the pool size), ``check_resets``, ``render_cost``.

Only commands live at this level (``tests/test_benchmarks_layout.py``). Packages hold what they
share: ``running`` (episodes, records, workers and the reproducibility check behind ``run``),
``reporting`` (report sections, statistics, episode pictures and videos), ``data`` (scene
workers of the dataset commands), ``models``, ``env_checks`` (a procedural pool's timed
episodes in a process of its own, behind ``procedural_timing``).
"""
