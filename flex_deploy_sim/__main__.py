"""Run the batch command: ``python -m flex_deploy_sim``."""

import sys

from flex_deploy_sim.studies.cli import main


if __name__ == '__main__':
    sys.exit(main())
