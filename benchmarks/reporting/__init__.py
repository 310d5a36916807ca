"""Run reports: summary sections, breakdowns, the HTML page, and the statistics behind them
(Wilson intervals, exact McNemar)."""
