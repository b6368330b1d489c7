"""``python -m qsslap.cli ...``: the same as the ``qsslap`` executable."""

from . import console_main

console_main()
