"""``python -m handopt``: the same command line as ``handopt``."""
from handopt.cli import main

main(prog_name="handopt")
