"""``python -m fjm_verify`` runs the command line."""

from .cli import main

main()
