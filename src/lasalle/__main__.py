"""``python -m lasalle``: the command line of :mod:`lasalle.cli`."""

from .cli import main

main()
