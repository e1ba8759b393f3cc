"""``python -m sensorless`` is the ``sensorless`` command."""

from sensorless.cli import main

raise SystemExit(main())
