"""``python -m fjm_verify`` runs the command line."""

from .cli import main

if __name__ == "__main__":  # only when run, never when imported
    main()
