"""``python -m lpopt`` runs the lpopt command line."""

from .cli import main

main()
