"""``python -m micropush``: the command line."""

from micropush.cli import main

raise SystemExit(main())
