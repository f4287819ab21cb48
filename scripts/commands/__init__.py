"""Subcommands of ``certgrasp``; each module here is discovered automatically by :mod:`scripts.cli`."""
