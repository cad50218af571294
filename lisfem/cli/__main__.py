"""``python -m lisfem.cli``."""

from lisfem.cli import console_main

console_main()
