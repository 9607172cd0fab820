"""Subcommands of ``vantage``: one module each (see ``planner.cli``)."""
