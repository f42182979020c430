"""Subcommands of the ``gearsim`` CLI: one module each, with ``add_parser`` and ``run``."""
