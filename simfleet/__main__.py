"""``python -m simfleet``: the same as the ``simfleet`` console script."""

from simfleet.cli import main

raise SystemExit(main())
