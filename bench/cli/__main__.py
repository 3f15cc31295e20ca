"""`python -m bench.cli ...`, as `shadebench ...`."""
import sys

from . import main

sys.exit(main())
