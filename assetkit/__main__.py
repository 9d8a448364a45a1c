"""``python -m assetkit``: the command line (same as the ``assetkit`` script)."""

from .cli import main

main()
