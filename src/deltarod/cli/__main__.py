"""``python -m deltarod.cli``: the ``deltarod`` command."""

from . import main

main()
