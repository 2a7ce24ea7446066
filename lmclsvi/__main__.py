"""``python -m lmclsvi ...`` is the ``lmclsvi`` command."""
import sys

from lab.cli import main

sys.exit(main())
