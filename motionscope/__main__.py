import sys

from motionscope.cli import main

sys.exit(main())
