"""Command-line tools: experiment, benchmark, launcher, recorder and analysis."""
