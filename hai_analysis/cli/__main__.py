"""``python -m hai_analysis.cli``: the command line."""

from . import main

main()
