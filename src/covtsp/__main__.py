"""``python -m covtsp`` runs the command-line interface."""

from covtsp.cli import main

raise SystemExit(main())
