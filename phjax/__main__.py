import sys

from phjax.cli import main

sys.exit(main())
