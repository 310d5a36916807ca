"""Benchmark scripts. The runner is ``python -m benchmarks.run`` (see ``benchmarks.run``).

Runner modules: ``episode_runner`` (one episode → one record), ``results_store`` (crash-safe
``episodes.jsonl`` with resume), ``parallel`` (process pool and Ray backends),
``statistics`` (Wilson intervals, exact McNemar), ``report`` (summary table, CSV, chart),
``run_header`` (``run.json``), ``run_plan`` (checks, output folder, plan and command
history of a run), ``policy_loading`` (policy specs), ``policy_server``
(policies in their own process over ZeroMQ), ``episode_snapshot`` (annotated pictures of
episodes), ``episode_video`` (mp4 of the executed grasp) and ``compare_runs`` (check two runs agree episode by episode).
"""
