"""``python -m georotor.paper --out DIR [--h H] [--T T] [--sweep]``: see georotor.paper.figure."""

from .figure import main

raise SystemExit(main())
