import sys

from cartpend.cli import main

sys.exit(main())
