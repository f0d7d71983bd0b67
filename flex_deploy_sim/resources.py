"""Locate the files bundled with flex_deploy_sim (configuration and scenarios).

A source checkout keeps them in ``config/`` next to the package directory; an installed
package (colcon install, ROS 2 workspace) keeps them under
``<prefix>/share/flex_deploy_sim/config``, found through the ament index
(``AMENT_PREFIX_PATH``). The files that belong to the running code win: the checkout's when
the code runs from a checkout, the installed ones otherwise.
"""

from pathlib import Path
import stat

PACKAGE_NAME = 'flex_deploy_sim'
_FILE_KINDS = ((stat.S_ISFIFO, 'a FIFO (named pipe)'), (stat.S_ISCHR, 'a character device'),
               (stat.S_ISBLK, 'a block device'), (stat.S_ISSOCK, 'a socket'))


def file_kind(mode):
    """Return what a non-regular, non-directory file of ``st_mode`` is, for a message."""
    return next((text for test, text in _FILE_KINDS if test(mode)), 'not a regular file')


_CHECKOUT = Path(__file__).resolve().parent.parent


def _checkout_config_dir():
    """Return the checkout's ``config/`` if this code runs from a source checkout, or None."""
    config = _CHECKOUT / 'config'
    if (_CHECKOUT / 'package.xml').is_file() and config.is_dir():
        return config
    return None


def _share_config_dir():
    """Return ``share/flex_deploy_sim/config`` of an installed package, or None."""
    try:
        from ament_index_python.packages import get_package_share_directory
        from ament_index_python.packages import PackageNotFoundError
    except ImportError:
        return None
    try:
        share = Path(get_package_share_directory(PACKAGE_NAME))
    except (PackageNotFoundError, LookupError, ValueError, OSError):
        return None
    config = share / 'config'
    return config if config.is_dir() else None


def _config_dirs():
    """Return the existing config directories, the one that wins first."""
    return [d for d in (_checkout_config_dir(), _share_config_dir()) if d is not None]


def config_dir():
    """Return the directory that holds the bundled configuration files.

    The checkout's ``config/`` when running from a source checkout, else the installed
    ``share/flex_deploy_sim/config``. If neither exists, the checkout's path is returned
    (it does not exist then).
    """
    dirs = _config_dirs()
    return dirs[0] if dirs else _CHECKOUT / 'config'


def bundled_scenarios():
    """Return the bundled scenarios: a dict scenario name (file stem) -> Path of its YAML file.

    The dict is sorted by name. When a name exists both in the checkout and in an installed
    share directory, the file of the winning directory (see :func:`config_dir`) is returned.
    """
    found = {}
    for directory in _config_dirs():
        scenarios = directory / 'scenarios'
        if not scenarios.is_dir():
            continue
        for path in sorted(scenarios.glob('*.yaml')):
            if path.is_file():
                found.setdefault(path.stem, path)
    return dict(sorted(found.items()))
