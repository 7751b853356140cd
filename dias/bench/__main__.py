"""``python -m dias.bench``, the same as ``dias-bench``."""

from dias.bench.cli import main

raise SystemExit(main())
