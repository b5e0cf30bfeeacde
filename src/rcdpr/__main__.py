import sys

from rcdpr.cli import main

sys.exit(main())
