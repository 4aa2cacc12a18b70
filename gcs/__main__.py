"""``python -m gcs``: the same as the ``gcs`` console script."""

from gcs.cli import main

raise SystemExit(main())
