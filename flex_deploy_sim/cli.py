"""The batch command ``python -m flex_deploy_sim``: argument parsing and sub-commands.

Sub-commands:

- ``info``: print the version and the bundled scenarios.
- ``simulate``: provided by :mod:`flex_deploy_sim.batch` (the FE core) when that module
  exists; it registers itself through ``batch.add_parser(subparsers)``.

Each sub-command parser sets ``func``, called with the parsed arguments; its return value is
the exit code.
"""

import argparse
import importlib
import importlib.util

from flex_deploy_sim import __version__
from flex_deploy_sim import resources


def _cmd_info(args):
    """Print the version, the config directory and the bundled scenarios; return 0."""
    print(f'flex_deploy_sim {__version__}')
    print(f'config directory: {resources.config_dir()}')
    scenarios = resources.bundled_scenarios()
    if scenarios:
        print(f'bundled scenarios ({len(scenarios)}):')
        width = max(len(name) for name in scenarios)
        for name, path in scenarios.items():
            print(f'  {name:<{width}}  {path}')
    else:
        print('bundled scenarios: none found')
    return 0


def _add_optional_commands(subparsers):
    """Register sub-commands of modules that may not exist yet (``batch``: ``simulate``)."""
    if importlib.util.find_spec('flex_deploy_sim.batch') is not None:
        batch = importlib.import_module('flex_deploy_sim.batch')
        batch.add_parser(subparsers)


def build_parser():
    """Return the argument parser of the batch command, with every available sub-command."""
    parser = argparse.ArgumentParser(
        prog='python -m flex_deploy_sim',
        description='Deployment dynamics of flexible space structures: batch command.')
    parser.add_argument('--version', action='version', version=f'%(prog)s {__version__}')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND')
    subparsers.required = True
    info = subparsers.add_parser('info', help='print the version and the bundled scenarios')
    info.set_defaults(func=_cmd_info)
    _add_optional_commands(subparsers)
    return parser


def main(argv=None):
    """Parse ``argv`` (default: ``sys.argv[1:]``), run the sub-command, return its exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    code = args.func(args)
    return 0 if code is None else int(code)
