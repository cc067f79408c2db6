"""``python -m cpartnr``."""

from cpartnr.cli.main import main

main()
