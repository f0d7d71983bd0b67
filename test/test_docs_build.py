"""The documentation builds and its links resolve.

Two checks. ``test_sphinx_build`` builds the documentation (Sphinx with MyST, ``docs/conf.py``)
in a subprocess with warnings as errors, so a warning fails the test and names itself.
``test_relative_links`` needs no Sphinx: every relative link and image of the Markdown pages
(the front page, ``config/README.md`` and ``docs/**/*.md``) names an existing file and, where
it gives an ``#anchor``, a heading of that file under GitHub's slug rule.
"""

from pathlib import Path
import re
import subprocess
import sys
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted([ROOT / 'README.md', ROOT / 'config' / 'README.md',
                *(ROOT / 'docs').rglob('*.md')])

_FENCE = re.compile(r'^ {0,3}(`{3,}|~{3,})')
_ATX = re.compile(r'^ {0,3}(#{1,6})[ \t]+(.*?)(?:[ \t]+#+)?[ \t]*$')
_CODE_SPAN = re.compile(r'(`+)(.+?)\1', re.S)
_INLINE_LINK = re.compile(r'\]\(\s*(<[^>\n]*>|[^\s()]*(?:\([^\s()]*\)[^\s()]*)*)'
                          r'(?:\s+(?:"[^"]*"|\'[^\']*\'|\([^)]*\)))?\s*\)')
_REF_DEF = re.compile(r'^ {0,3}\[[^\]]+\]:\s*(<[^>\n]*>|\S+)', re.M)
_HTML_REF = re.compile(r'<(?:img|a|source)\b[^>]*?\b(?:src|href)\s*=\s*["\']([^"\']+)["\']',
                       re.I)
_HTML_ANCHOR = re.compile(r'<a\b[^>]*?\b(?:id|name)\s*=\s*["\']([^"\']+)["\']', re.I)
_COMMENT = re.compile(r'<!--.*?-->', re.S)
_SCHEME = re.compile(r'^[A-Za-z][A-Za-z0-9+.-]*:')


def _prose_lines(text):
    """Yield ``(is_prose, line)``: lines inside fenced code blocks are not prose."""
    fence = None
    for line in text.splitlines():
        match = _FENCE.match(line)
        if fence is None:
            if match:
                fence = match.group(1)
                yield False, line
            else:
                yield True, line
        else:
            if match and match.group(1)[0] == fence[0] and len(match.group(1)) >= len(fence) \
                    and not line.strip()[len(match.group(1)):].strip():
                fence = None
            yield False, line


def _prose(text):
    """Return ``text`` without fenced code blocks, HTML comments and code spans."""
    kept = '\n'.join(line if prose else '' for prose, line in _prose_lines(text))
    kept = _COMMENT.sub(lambda m: '\n' * m.group(0).count('\n'), kept)
    return _CODE_SPAN.sub(lambda m: ' ' * len(m.group(0)), kept)


def slug(heading):
    """Return GitHub's anchor of a heading's Markdown text (before de-duplication).

    The heading is reduced to the text it renders (code spans keep their content; links and
    images keep their text; emphasis marks go), lowercased; every character but letters,
    digits, ``_``, ``-`` and spaces is dropped and every space becomes ``-``.
    """
    text = re.sub(r'!?\[([^\]]*)\]\([^)]*\)', r'\1', heading)  # links and images: the text
    # Code spans keep their content as it is: its * and _ are hidden from the emphasis rules.
    text = _CODE_SPAN.sub(
        lambda m: m.group(2).strip().replace('*', '\0').replace('_', '\1'), text)
    text = re.sub(r'<[^>]+>', '', text)  # inline HTML tags
    text = re.sub(r'(?<!\w)_+|_+(?!\w)', '', text)  # emphasis underscores
    text = text.replace('*', '').replace('\0', '*').replace('\1', '_')
    text = text.strip().lower()
    return ''.join(c for c in text if c.isalnum() or c in '_- ').replace(' ', '-')


def anchors(path):
    """Return the anchors of a Markdown file: its headings' GitHub slugs and HTML ids."""
    text = path.read_text(encoding='utf-8')
    seen = {}
    found = set()
    for prose, line in _prose_lines(text):
        match = _ATX.match(line) if prose else None
        if not match:
            continue
        base = slug(match.group(2))
        count = seen.get(base, 0)
        seen[base] = count + 1
        found.add(base if count == 0 else f'{base}-{count}')
    found.update(_HTML_ANCHOR.findall(_prose(text)))
    return found


def links(path):
    """Return ``(line, target)`` of every link and image destination in a Markdown file.

    The line is the one of the destination (a link's text may span lines).
    """
    text = _prose(path.read_text(encoding='utf-8'))
    found = []
    for pattern in (_INLINE_LINK, _REF_DEF, _HTML_REF):
        for match in pattern.finditer(text):
            target = match.group(1).strip()
            if target.startswith('<') and target.endswith('>'):
                target = target[1:-1]
            found.append((text.count('\n', 0, match.start()) + 1, target))
    return sorted(found)


def broken_links(path):
    """Return a message for each relative link of ``path`` that does not resolve."""
    problems = []
    cache = {}
    for line, target in links(path):
        if _SCHEME.match(target) or target.startswith('//'):
            continue  # external (http, https, mailto): not checked here
        where = f'{path.relative_to(ROOT)}:{line}: ({target})'
        file_part, _, anchor = target.partition('#')
        dest = (path.parent / unquote(file_part)).resolve() if file_part else path
        if not dest.exists():
            problems.append(f'{where} no such file {dest.relative_to(ROOT)}'
                            if dest.is_relative_to(ROOT) else f'{where} no such file {dest}')
            continue
        if not dest.is_relative_to(ROOT):
            problems.append(f'{where} points outside the checkout')
            continue
        if not anchor:
            continue
        if dest.suffix != '.md':
            problems.append(f'{where} an anchor into a file that is not Markdown')
            continue
        if dest not in cache:
            cache[dest] = anchors(dest)
        if unquote(anchor) not in cache[dest]:
            near = sorted(a for a in cache[dest] if anchor.split('-')[0] in a)[:5]
            problems.append(f'{where} no heading #{anchor} in {dest.relative_to(ROOT)}'
                            + (f' (headings like it: {near})' if near else ''))
    return problems


def test_slug_rule():
    """The slug rule gives GitHub's anchors on the kinds of heading the pages have."""
    assert slug('Physics core') == 'physics-core'
    assert slug('`bars[k]`') == 'barsk'
    assert slug("The report's findings (section 5), checked") == \
        'the-reports-findings-section-5-checked'
    assert slug('summary and recover: checking and repairing a recording') == \
        'summary-and-recover-checking-and-repairing-a-recording'
    assert slug('The projected integrator (`flex_deploy_sim/reduced/projected.py`)') == \
        'the-projected-integrator-flex_deploy_simreducedprojectedpy'
    assert slug('M0/10, 2 elements') == 'm010-2-elements'
    assert slug('Schedules (prescribed angles, rad)') == 'schedules-prescribed-angles-rad'
    assert slug('A *bold* _word_ and [a link](x.md)') == 'a-bold-word-and-a-link'
    assert slug('`_private` and `a*b`') == '_private-and-ab'


def test_link_parser(tmp_path):
    """Links spanning lines, images, titles and anchors are found; code is skipped."""
    page = tmp_path / 'page.md'
    page.write_text('# Top\n\nSee [the\nother page](other.md#a-b "title") and ![img](i.png).\n'
                    '`[not](code.md)`\n\n```\n[not](fenced.md)\n```\n[ref]: ref.md\n'
                    '<img src="pic.gif" alt="x">\n[web](https://example.com/x#y)\n',
                    encoding='utf-8')
    assert links(page) == [(4, 'i.png'), (4, 'other.md#a-b'), (10, 'ref.md'),
                           (11, 'pic.gif'), (12, 'https://example.com/x#y')]


def test_duplicate_headings_numbered(tmp_path):
    """A repeated heading's anchors are numbered as GitHub numbers them."""
    page = tmp_path / 'page.md'
    page.write_text('# Performance\n\n## Performance\n\n```\n# not a heading\n```\n',
                    encoding='utf-8')
    assert anchors(page) == {'performance', 'performance-1'}


def test_relative_links():
    """Every relative link and image of the Markdown pages resolves, with its anchor."""
    assert ROOT / 'README.md' in PAGES
    problems = [p for page in PAGES for p in broken_links(page)]
    assert not problems, 'broken relative links:\n' + '\n'.join(problems)


def test_sphinx_build(tmp_path):
    """``sphinx-build -W --keep-going`` builds the HTML documentation without a warning."""
    for module in ('sphinx', 'myst_parser'):
        try:
            __import__(module)
        except ImportError:  # pragma: no cover - the pinned venv has both
            pytest.fail(f'{module} is not installed (requirements.txt pins it)')
    out = tmp_path / 'html'
    cmd = [sys.executable, '-m', 'sphinx', '-W', '--keep-going', '-q', '-b', 'html',
           '-c', str(ROOT / 'docs'), '-d', str(tmp_path / 'doctrees'), str(ROOT), str(out)]
    result = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, (
        f'sphinx-build failed (exit {result.returncode}):\n{result.stderr}\n{result.stdout}')
    for page in ('index.html', 'docs/index.html', 'README.html', 'config/README.html',
                 'docs/api.html'):
        assert (out / page).is_file(), page
    api = (out / 'docs' / 'api.html').read_text(encoding='utf-8')
    for name in ('flex_deploy_sim.simulation.Simulation',
                 'flex_deploy_sim.scenario.loader.load_scenario',
                 'flex_deploy_sim.scenario.loader.scenario_from_dict',
                 'flex_deploy_sim.scenario.loader.apply_overrides',
                 'flex_deploy_sim.scenario.loader.list_bundled',
                 'flex_deploy_sim.scenario.loader.Scenario',
                 'flex_deploy_sim.fem.observables.Observation',
                 'flex_deploy_sim.fem.observables.observe',
                 'flex_deploy_sim.studies.closed_form.hub_angle',
                 'flex_deploy_sim.recording.recorder.McapRecorder',
                 'flex_deploy_sim.recording.recorder.read_messages'):
        assert f'id="{name}"' in api, f'{name} missing from the API reference'
