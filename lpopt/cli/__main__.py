"""``python -m lpopt.cli`` runs the lpopt command line."""

from . import main

main()
