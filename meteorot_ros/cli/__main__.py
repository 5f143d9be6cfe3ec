import sys

from meteorot_ros.cli import main

sys.exit(main())
