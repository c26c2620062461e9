"""The documentation's promises.

- docs/api.md: every ```python block runs from the repository root and prints exactly the
  ```text block that follows it.
- No tracked product file (code, docs, config, scripts, benchmarks; test/ excluded) narrates
  history or credits work: the words of WORDS, except the legitimate uses in ALLOWED and the
  hits in other owners' files listed in KNOWN (to be cleared there).
- The README's links and figures exist, and the figures stay small.
"""
from __future__ import annotations

import fnmatch
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
API = ROOT / 'docs' / 'api.md'
EXAMPLE = re.compile(r'```python\n(.*?)\n```\s*\n```text\n(.*?)\n```', re.S)


def _examples() -> list:
    return EXAMPLE.findall(API.read_text())


def _env() -> dict:
    """The working tree's sources first (the venv holds an installed copy of the packages)."""
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(
        [str(ROOT / p) for p in ('admire_sim_ros', 'pftc_ros', 'fault_injector_ros',
                                 'viz_bridge_ros')] + [env.get('PYTHONPATH', '')])
    return env


def test_every_python_block_of_api_md_has_its_output():
    text = API.read_text()
    assert text.count('```python') == len(_examples()) == 3


@pytest.mark.parametrize('index', range(3), ids=['design', 'simulate', 'campaign'])
def test_api_example_prints_what_api_md_shows(index):
    code, expected = _examples()[index]
    proc = subprocess.run([sys.executable, '-c', code], cwd=ROOT, env=_env(), text=True,
                          capture_output=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip().splitlines() == expected.strip().splitlines()


# --- words that narrate history or credit work -----------------------------------------------

WORDS = {
    'helper-N': r'\bhelper-\d+',
    'session': r'\bsessions?\b',               # start_new_session (subprocess) is one word
    'issue N': r'\bissues? ?#?\d+',
    'used to': r'\bused to\b',
    'before, ': r'\bbefore, ',
    'no longer': r'\bno longer\b',
    'date': r'\b20\d\d-\d\d-\d\d\b',
    'working period': r'\bworking periods?\b',
    'commit hash': r'\bcommit [0-9a-f]{7,40}\b',
    'probe on': r'\bprobe on\b',
    'slower day': r'\bslow(er)? day\b',
}

#: legitimate uses: (file pattern, word, a regex the line must match)
ALLOWED = [
    # the benchmarks' figures carry the date they were measured on: the one place for dates
    ('docs/benchmarks.md', 'date', r''),
    # a gains file records when it was designed (part of its hashed payload)
    ('config/gains/*.json', 'date', r'"created_utc": "20\d\d-'),
    # "used to" + a verb of purpose
    ('requirements.txt', 'used to', r'used to check recordings'),
    # a state at run time, not a history
    ('fault_injector_ros/fault_injector_ros/registry.py', 'no longer', r'can no longer conflict'),
    ('pftc_ros/pftc_ros/ros/recorder_node.py', 'no longer', r'no longer (knows|names)'),
    ('docs/node_graph.md', 'no longer', r'graph no longer knows'),
]

#: hits in files of other owners, to be cleared there: (file, word, how many; the lines when
#: this list was made in the comment). A new hit beyond the count fails.
KNOWN = [
]

#: the files this test's owner keeps clean (no entry of KNOWN may name one)
OWN = ['README.md', 'docs/*.md', 'docs/figures/*', 'scripts/figures.py', 'run.sh']
OWN_EXCEPT = []


def _own(path: str) -> bool:
    return (any(fnmatch.fnmatch(path, p) for p in OWN)
            and not any(fnmatch.fnmatch(path, p) for p in OWN_EXCEPT))


def _tracked() -> list:
    if shutil.which('git') is None or not (ROOT / '.git').exists():
        pytest.skip('not a git work tree: the tracked files are unknown')
    out = subprocess.run(['git', 'ls-files', '-z'], cwd=ROOT, capture_output=True, check=True)
    return [p for p in out.stdout.decode().split('\0')
            if p and not p.startswith('test/') and (ROOT / p).is_file()]


def _hits() -> list:
    """(file, line number, word, line) of every use of a word of WORDS in a tracked file."""
    words = {w: re.compile(rx, re.I) for w, rx in WORDS.items()}
    hits = []
    for path in _tracked():
        data = (ROOT / path).read_bytes()
        if b'\0' in data[:8192]:
            continue                                    # binary (figures)
        for n, line in enumerate(data.decode('utf-8', 'replace').splitlines(), 1):
            for w, rx in words.items():
                if rx.search(line):
                    hits.append((path, n, w, line.strip()))
    return hits


def _allowed(path, word, line) -> bool:
    return any(fnmatch.fnmatch(path, p) and w == word and re.search(rx, line)
               for p, w, rx in ALLOWED)


def test_no_product_file_narrates_history_or_credits_work():
    known = {(p, w): n for p, w, n in KNOWN}
    seen, bad = {}, []
    for p, n, w, line in _hits():
        if _allowed(p, w, line):
            continue
        seen[p, w] = seen.get((p, w), 0) + 1
        if seen[p, w] > known.get((p, w), 0):
            bad.append((p, n, w, line))
    assert not bad, 'words that narrate history or credit work:\n' + '\n'.join(
        f'{p}:{n}: {w!r}: {line[:120]}' for p, n, w, line in bad)


def test_the_known_hits_are_in_other_owners_files():
    assert not [p for p, _, _ in KNOWN if _own(p)]


# --- the README's links and figures --------------------------------------------------------

def test_readme_links_and_figures_exist_and_figures_are_small():
    text = (ROOT / 'README.md').read_text()
    assert len(text.splitlines()) <= 130
    links = re.findall(r'\]\(([^)#]+)\)', text)
    assert links
    missing = [link for link in links if not (ROOT / link).exists()]
    assert not missing, f'README.md links to missing files: {missing}'
    figures = [link for link in links if link.startswith('docs/figures/')]
    assert 2 <= len(figures) <= 3
    for f in figures:
        assert (ROOT / f).stat().st_size < 300_000, f


def test_readme_names_the_two_commands_as_they_are():
    text = (ROOT / 'README.md').read_text()
    assert './run.sh' in text and 'scripts/test.sh' in text
    for script in ('run.sh', 'scripts/test.sh'):
        body = (ROOT / script).read_text()
        assert 'scripts/bootstrap.sh' in body, f'{script} does not set itself up'
    # the main job's steps as the README lists them: what run.sh runs and what each writes
    run_sh = (ROOT / 'run.sh').read_text()
    steps = {'pftc-design': 'reports/gains/', 'pftc-report': 'reports/report.md',
             'pftc-campaign config/campaigns/faults.yaml': 'reports/campaign_faults/summary.md',
             'pftc-envelope': 'reports/envelope/envelope.md', 'launch.sh': 'reports/runs/<run>/'}
    for command, output in steps.items():
        assert command in run_sh, f'run.sh does not run {command}'
        assert output in text, f'README.md does not say that ./run.sh writes {output}'
    assert '"$PFTC_VENV/bin/ruff" check' in (ROOT / 'scripts/test.sh').read_text()
    assert 'ruff' in text and 'pytest' in text


def test_testing_md_names_every_test_file():
    """docs/testing.md says what each test file checks: none left out, none that is gone."""
    text = (ROOT / 'docs' / 'testing.md').read_text()
    files = {p.name for p in (ROOT / 'test').glob('test_*.py')}
    named = set(re.findall(r'`(test_[a-z0-9_]+\.py)`', text))
    assert files - named == set(), f'not in docs/testing.md: {sorted(files - named)}'
    assert named - files == set(), f'in docs/testing.md but not in test/: {sorted(named - files)}'
