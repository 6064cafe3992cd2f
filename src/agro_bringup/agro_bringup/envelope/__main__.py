"""``python -m agro_bringup.envelope SWEEP [options]`` (= ``agro envelope``)."""
import sys

from agro_bringup.envelope.cli import main

sys.exit(main())
