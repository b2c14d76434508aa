# Google Benchmark programs, one per measured issue.
