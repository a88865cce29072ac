import sys

from cbatui.cli import main

sys.exit(main())
