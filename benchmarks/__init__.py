"""Runnable benchmark modules (``python -m benchmarks.<name> --help``); each takes --json."""
