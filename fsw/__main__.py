"""``python -m fsw``: one vehicle's flight computer as its own process (see :mod:`fsw.computer`)."""
import sys

from fsw.computer import main

sys.exit(main())
