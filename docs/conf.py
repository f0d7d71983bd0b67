"""Sphinx configuration of flex_deploy_sim's documentation (Sphinx with MyST, as rosdoc2).

The source directory is the checkout root and this directory holds only the configuration,
so the front page (``README.md``), the scenario keys (``config/README.md``) and the pages
under ``docs/`` keep the relative links they have on GitHub. Build from the checkout root::

    sphinx-build -W --keep-going -b html -c docs . build/docs

and open ``build/docs/index.html`` (a redirect to ``docs/index.html``).
``test/test_docs_build.py`` runs the same build.
"""

import importlib
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)  # autodoc imports the package from the checkout

project = 'flex_deploy_sim'
author = 'flex_deploy_sim contributors'
copyright = 'flex_deploy_sim contributors'
version = release = importlib.import_module('flex_deploy_sim').__version__

extensions = [
    'myst_parser',
    'sphinx.ext.autodoc',
    'sphinx.ext.napoleon',
]

root_doc = 'docs/index'
source_suffix = {'.md': 'markdown'}
# Only the documentation: the front page, the scenario keys and the pages under docs/.
include_patterns = ['README.md', 'config/README.md', 'docs/**']
exclude_patterns = [
    '.git', '.venv', 'build', 'install', 'log', 'runs', '**/__pycache__', '.pytest_cache',
    'docs/conf.py',
]

# GitHub-style anchors of the headings (h1 to h6), so that ``page.md#section`` links resolve.
myst_heading_anchors = 6

# Not ``'members': True`` here: Sphinx 9 lets that default override a directive's own
# ``:members: a, b`` list (docs/api.md names the public members of each module).
autodoc_default_options = {'member-order': 'bysource'}
napoleon_google_docstring = True
napoleon_numpy_docstring = False
# An ``Attributes:`` section as a field list: a property documented there and as a member
# (``Observation.hinge_error``) is then described once.
napoleon_use_ivar = True

html_theme = 'alabaster'
html_title = 'flex_deploy_sim'
html_static_path = []


def _front_redirect(app, exception):
    """Write ``index.html`` at the output root, a redirect to the index under ``docs/``."""
    if exception is not None or app.builder.format != 'html':
        return
    target = app.builder.get_target_uri(root_doc)
    page = ('<!DOCTYPE html>\n<html><head><meta charset="utf-8">'
            f'<meta http-equiv="refresh" content="0; url={target}">'
            f'<title>{project}</title></head>'
            f'<body><a href="{target}">{project} documentation</a></body></html>\n')
    with open(os.path.join(app.outdir, 'index.html'), 'w', encoding='utf-8') as f:
        f.write(page)


def setup(app):
    """Register the redirect at the output root."""
    app.connect('build-finished', _front_redirect)
