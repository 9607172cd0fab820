"""Benchmarks for ``vantage bench``: one module per area, each with ``run(quick: bool) -> dict``."""
