"""The ``handopt`` command line: :func:`main` is the click group (``handopt.cli.main``)."""
from handopt.cli.main import main

__all__ = ["main"]
