"""``python -m hils``: the same command as ``hils``."""

from .cli import main

main()
