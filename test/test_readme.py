"""README's first screen: the two commands CI uses, what the project does, a picture.

README.md holds the two commands that work on a fresh machine (the main job and every test,
set-up included; the test command is the one ``.ci/run`` runs), at most 150 lines, a Mermaid
diagram near the top, and links; the reference parts live in ``docs/``. Every relative link
in README.md and docs/*.md points at a file that exists (and, into a Markdown file, at a
heading that exists).
"""

import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
README = os.path.join(ROOT, 'README.md')
DOCS = os.path.join(ROOT, 'docs')

LINK = re.compile(r'\[[^\]]*\]\(([^)\s]+)\)')


def _read(path):
    with open(path, encoding='utf-8') as f:
        return f.read()


def _commands(text):
    """Return the indented command lines of README's first block, as (command, comment)."""
    lines = text.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith('    '))
    block = []
    for ln in lines[start:]:
        if not ln.startswith('    '):
            break
        command, _, comment = ln.strip().partition('#')
        block.append((command.strip(), comment.strip()))
    return block


def _ci_commands():
    """Return the commands .ci/run runs (lines that are not comments, set or cd)."""
    out = []
    for ln in _read(os.path.join(ROOT, '.ci', 'run')).splitlines():
        ln = ln.strip()
        if ln and not ln.startswith(('#', 'set ', 'cd ')):
            out.append(ln)
    return out


def test_the_first_two_commands_are_the_main_job_and_the_test_suite_ci_runs():
    text = _read(README)
    first = text.splitlines()
    assert first[0].startswith('# ')
    commands = _commands(text)
    assert [c for c, _ in commands] == ['scripts/run.sh', 'scripts/test.sh']
    assert 'sets up if needed' in commands[0][1] and 'sets up if needed' in commands[1][1]
    # they are the first thing after the title
    assert [ln for ln in first[1:4] if ln.strip()] == [first[2], first[3]]
    for command, _ in commands:
        path = os.path.join(ROOT, command)
        assert os.path.isfile(path), command
        assert 'setup.sh' in _read(path), command
    # CI runs exactly README's test command
    assert _ci_commands() == ['bash scripts/test.sh']


def test_the_readme_is_one_screen_of_summary_with_a_mermaid_picture():
    lines = _read(README).splitlines()
    assert len(lines) <= 150, len(lines)
    opening = [i for i, ln in enumerate(lines) if ln.strip() == '```mermaid']
    assert opening, 'README.md has no ```mermaid block'
    assert opening[0] < 40, 'the picture is not near the top (line %d)' % (opening[0] + 1)
    for i in opening:
        assert any(ln.strip() == '```' for ln in lines[i + 1:]), 'unclosed mermaid block'
    assert '## The verdict' in lines
    assert '## Where to read on' in lines


def _slug(heading):
    """Return GitHub's anchor of a Markdown heading."""
    text = heading.strip().lower()
    text = re.sub(r'[^\w\- ]', '', text)
    return text.replace(' ', '-')


def _anchors(path):
    anchors = set()
    fenced = False
    for ln in _read(path).splitlines():
        if ln.startswith('```'):
            fenced = not fenced
        elif not fenced and re.match(r'#{1,6} ', ln):
            anchors.add(_slug(ln.lstrip('#')))
    return anchors


def _markdown_files():
    files = [README]
    files += sorted(os.path.join(DOCS, f) for f in os.listdir(DOCS) if f.endswith('.md'))
    return files


def test_docs_holds_the_reference_parts():
    names = {f for f in os.listdir(DOCS) if f.endswith('.md')}
    assert {'usage.md', 'graph.md', 'studies.md', 'results.md', 'architecture.md',
            'development.md'} <= names
    linked = set(LINK.findall(_read(README)))
    for name in names:
        assert 'docs/' + name in linked, 'README does not link docs/%s' % name
        assert _read(os.path.join(DOCS, name)).startswith('# '), name


def test_every_relative_link_points_at_a_file_that_exists():
    broken = []
    checked = 0
    for path in _markdown_files():
        for target in LINK.findall(_read(path)):
            if re.match(r'[a-z][a-z0-9+.-]*:', target):
                continue  # http:, https:, mailto:
            file_part, _, anchor = target.partition('#')
            resolved = os.path.normpath(os.path.join(os.path.dirname(path), file_part)) \
                if file_part else path
            checked += 1
            if not os.path.exists(resolved):
                broken.append('%s: %s' % (os.path.relpath(path, ROOT), target))
                continue
            if anchor and resolved.endswith('.md') and anchor not in _anchors(resolved):
                broken.append('%s: %s (no such heading)' % (os.path.relpath(path, ROOT), target))
    assert checked > 10
    assert not broken, '\n'.join(broken)
