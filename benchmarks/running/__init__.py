"""The runner's machinery behind ``python -m benchmarks.run``: ``episode_runner`` (one episode,
one record), ``supervised_runner`` (policy calls in a supervised worker), ``parallel``
(process pool and Ray backends), ``results_store`` (crash-safe ``episodes.jsonl`` with resume)
and ``output_lock`` (one writer per output folder), ``run_plan`` (checks, output folder, plan
and command history), ``run_header`` (``run.json``), ``policy_loading`` (policy specs), ``policy_files`` (the file
behind each label, so a resume never mixes two policies),
``episode_variants`` (evaluation variants of an episode), ``reproducibility_check``
(finished episodes replayed in fresh envs)."""
