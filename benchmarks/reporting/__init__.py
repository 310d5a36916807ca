"""Run reports: summary sections, breakdowns, the HTML page, and the statistics behind them
(Wilson intervals, exact McNemar); ``episode_snapshot`` and ``episode_video`` (annotated pictures
and mp4s of episodes, for ``run --videos`` and the report gallery)."""
