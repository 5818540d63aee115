"""Result files: the one writer for every published figure, and the check that a page quotes them.

Every table and number in README, EXPERIMENTS and BENCHMARKS comes from a
committed result file written here (issue 11): ``NAME.json`` (machine-read)
and ``NAME.md`` (the same, for a person), each holding

* ``metrics``: the figures (a flat or nested dict of numbers and strings),
* ``rows``: per-seed / per-run rows (a list of dicts, one table),
* ``command``: the exact command that wrote it,
* ``revision`` and ``dirty``: the git commit and whether the tree had changes,
* ``machine``: cores, CPU, Python, platform; ``date`` (UTC, ISO 8601).

**The convention for pages** (checked by ``tests/test_results.py``): a
section of a markdown page (the text from one heading to the next heading of
any level) that quotes results names its result files in an HTML comment::

    <!-- results: bench/results/table1_llm.json bench/results/table1_trig.json -->

Every number written in that section's prose and tables must then appear in
one of those files (JSON values, or numbers in their strings / markdown),
equal at the precision the page shows it: ``1.07e-4`` and ``0.000107`` match a
file's ``0.00010712``, ``1.2e-4`` does not match ``1.07e-4``; ``40,000``
matches ``40000``; ``62 %`` matches ``62.1`` or ``0.621``; a factor's
trailing ``x`` or ``×`` is allowed (``4.7x``).  Signs are not compared
(a hyphen in prose is no minus).  Not checked:
headings, code spans and blocks (commands, identifiers), links and image
paths, HTML comments, numbers glued to letters (``2R``, ``1a``, ``v2``) and
references (``Alg. 3``, ``Eq. 4``, ``Sec. V``, ``section 2.5``, ``Table 1``,
``EXPERIMENTS.md 4.3``: a section of a page) and versions (``Python 3.11``, ``ROS 2``),
dates and times of day (``2026-12-16``, ``2026-12-16T16:50:54+00:00``,
``16:44-17:10 UTC``: when a run happened is provenance, and the result file
records its own date), and a goal's figure (``goal 1.3x``, ``goal: 0
crashes``, ``goal < 2 s``: a target set in an issue, not a measurement; the
measured figure beside it is checked).

**Strict pages** (``check_page(..., require_declarations=True)``, applied to
README and BENCHMARKS): a section that quotes a number but declares no result
file is a problem too, so every figure on the page is backed by a file.
"""
import datetime
import json
import math
import os
import platform
import re
import subprocess
import sys

SCHEMA = 'isl_ros/result/v1'
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# -- provenance -------------------------------------------------------------------
def machine():
    """The machine a result came from: cores, CPU model, Python, platform."""
    cpu = platform.processor() or 'unknown'
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    cpu = line.split(':', 1)[1].strip()
                    break
    except OSError:
        pass
    return {'cores': os.cpu_count(), 'cpu': cpu, 'python': platform.python_version(),
            'platform': platform.platform()}


def machine_text(m=None):
    """'2 cores, <cpu>, Python 3.11.7' (the line the benchmark tables print)."""
    m = m or machine()
    return f"{m['cores']} cores, {m['cpu']}, Python {m['python']}"


def git_state(root=ROOT):
    """{'revision': commit or None, 'dirty': True/False/None} of the work tree at ``root`` (dirty: tracked
    files changed since that commit, other than result files under bench/results/)."""
    def git(*args):
        return subprocess.run(['git', '-C', root, *args], capture_output=True, text=True, timeout=20)
    try:
        rev = git('rev-parse', 'HEAD')
        if rev.returncode != 0:
            return {'revision': None, 'dirty': None}
        # result files a run of the same sequence wrote before this one are not code changes
        status = git('status', '--porcelain', '--untracked-files=no', '--', '.', ':(exclude)bench/results')
        return {'revision': rev.stdout.strip(), 'dirty': bool(status.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {'revision': None, 'dirty': None}


def command_line(argv=None):
    """The command that is running, as a person would type it (``python bench/x.py ...``, ``python -m pkg.mod ...``)."""
    argv = list(sys.argv if argv is None else argv)
    prog = argv[0] if argv else ''
    spec = getattr(sys.modules.get('__main__'), '__spec__', None)
    if spec is not None and spec.name:                       # python -m pkg.mod
        head = ['python', '-m', spec.name.removesuffix('.__main__')]
    elif prog.endswith('.py'):
        path = os.path.abspath(prog)
        head = ['python', os.path.relpath(path, ROOT) if path.startswith(ROOT + os.sep) else prog]
    else:
        head = [os.path.basename(prog) or 'python']
    return ' '.join(head + [_quote(a) for a in argv[1:]])


def _quote(a):
    return a if a and re.fullmatch(r'[\w@%+=:,./-]+', a) else "'" + a.replace("'", "'\\''") + "'"


# -- the writer -------------------------------------------------------------------
def _clean(v):
    """JSON-safe copy: numpy scalars/arrays to Python, NaN/inf to None (JSON has neither)."""
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if hasattr(v, 'tolist'):
        return _clean(v.tolist())
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    return v


def write_result(path, metrics, rows=None, *, command=None, title=None, notes='', table='', date=None):
    """Write ``PATH.json`` and ``PATH.md`` (``path`` may end in .json or .md); returns both paths.

    ``metrics`` a dict of figures, ``rows`` a list of dicts (one table: per seed,
    per run), ``command`` default: this process's command line, ``notes`` free
    text (markdown) printed under the title, ``table`` a script's own markdown
    table(s) of the rows, printed instead of the generic rows table (the JSON
    keeps the rows).
    """
    stem = re.sub(r'\.(json|md)$', '', os.fspath(path))
    doc = {'schema': SCHEMA, 'title': title or os.path.basename(stem),
           'command': command if command is not None else command_line(),
           **git_state(), 'machine': machine(),
           'date': (date or datetime.datetime.now(datetime.timezone.utc)).isoformat(timespec='seconds'),
           'metrics': _clean(metrics or {}), 'rows': _clean(rows or []), 'notes': notes, 'table': table}
    os.makedirs(os.path.dirname(os.path.abspath(stem)), exist_ok=True)
    with open(stem + '.json', 'w') as f:
        json.dump(doc, f, indent=1, sort_keys=False, allow_nan=False)
        f.write('\n')
    with open(stem + '.md', 'w') as f:
        f.write(result_markdown(doc))
    return stem + '.json', stem + '.md'


def read_result(path):
    """The dict a :func:`write_result` JSON holds (checked: schema and keys)."""
    with open(path) as f:
        doc = json.load(f)
    if not isinstance(doc, dict) or doc.get('schema') != SCHEMA:
        raise ValueError(f'{path}: not an {SCHEMA} result file')
    return doc


def _cell(v):
    if isinstance(v, float):
        return f'{v:.4g}'
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return '-' if v is None else str(v)


def _flat(d, prefix=''):
    for k, v in d.items():
        if isinstance(v, dict) and v:
            yield from _flat(v, f'{prefix}{k}.')
        else:
            yield f'{prefix}{k}', v


def result_markdown(doc):
    """The markdown page of a result dict (title, provenance, metrics, rows)."""
    dirty = {True: ' (with uncommitted changes)', False: '', None: ''}[doc.get('dirty')]
    lines = [f"# {doc['title']}", '']
    if doc.get('notes'):
        lines += [doc['notes'], '']
    lines += [f"Command: `{doc['command']}`", '',
              f"Revision: {doc.get('revision') or 'unknown'}{dirty}; machine: {machine_text(doc['machine'])}; "
              f"date: {doc['date']}.", '']
    if doc.get('table'):
        lines += [doc['table'].rstrip(), '']
    if doc['metrics']:
        lines += ['| metric | value |', '|---|---|']
        lines += [f'| {k} | {_cell(v)} |' for k, v in _flat(doc['metrics'])]
        lines.append('')
    if doc['rows'] and not doc.get('table'):          # a script's own table shows its rows
        cols = []
        for r in doc['rows']:
            cols += [k for k in r if k not in cols]
        lines += ['| ' + ' | '.join(cols) + ' |', '|' + '---|' * len(cols)]
        lines += ['| ' + ' | '.join(_cell(r.get(c)) for c in cols) + ' |' for r in doc['rows']]
        lines.append('')
    return '\n'.join(lines)


# -- the page check ---------------------------------------------------------------
DECLARATION = re.compile(r'<!--\s*results:\s*(.*?)-->', re.S)
_NUMBER = re.compile(
    r'(?<![\w.])(?P<num>\d{1,3}(?:,\d{3})+(?:\.\d+)?|\d+(?:\.\d+)?|\.\d+)'
    r'(?:[eE](?P<exp>[+-]?\d+)|·10\^(?P<pow>[+-]?\d+))?(?P<pct>\s?%)?(?:x(?!\w))?(?!\.?\w)')
_REFERENCE = re.compile(r'(?:\b(?:Alg|Eq|Sec|Fig|Table|Tables|section|sections|Section|issue|issues|Issue|l|line|lines|'
                        r'step|steps|Python|py|ROS)\.?|§|\.md)\s*$')


_DATE_TIME = re.compile(
    r'(?<![\w.])\d{4}-\d{2}-\d{2}(?:T\d{2}:\d{2}(?::\d{2})?(?:Z|[+-]\d{2}:\d{2})?)?(?!\w|\.\w)'   # ISO 8601 date
    r'|(?<![\w.:])\d{1,2}:\d{2}(?::\d{2})?(?:\s*[-–]\s*\d{1,2}:\d{2}(?::\d{2})?)?\s*UTC\b')  # time of day, UTC
_GOAL = re.compile(r'\bgoals?\b:?\s*(?:[<>≤≥]=?\s*)?$', re.I)


def _strip(text):
    """Prose without code, comments, links' targets, image paths, headings, dates and times."""
    text = re.sub(r'```.*?```', ' ', text, flags=re.S)
    text = re.sub(r'<!--.*?-->', ' ', text, flags=re.S)
    text = re.sub(r'`([\w/.-]+\.md)`', r'\1', text)      # a page's name stays: `EXPERIMENTS.md` 4.3 is a reference
    text = re.sub(r'`[^`]*`', ' ', text)
    text = _DATE_TIME.sub(' ', text)
    text = re.sub(r'!\[[^\]]*\]\([^)]*\)', ' ', text)
    text = re.sub(r'\]\([^)]*\)', '] ', text)
    return '\n'.join(line for line in text.splitlines() if not line.lstrip().startswith('#'))


class Quoted:
    """A number as a page shows it: its value and the resolution of its last digit."""

    def __init__(self, text, value, resolution, percent):
        self.text, self.value, self.resolution, self.percent = text, value, resolution, percent

    def matches(self, v):
        tol = 0.5 * self.resolution * (1 + 1e-9) + 1e-300
        cands = [abs(v)] + ([abs(v) * 100.0] if self.percent else [])
        return any(abs(c - self.value) <= tol for c in cands)

    def __repr__(self):
        return f'Quoted({self.text!r})'


def quoted_numbers(text):
    """The numbers a markdown text quotes (the convention's rules: module docstring)."""
    body = _strip(text)
    out = []
    for m in _NUMBER.finditer(body):
        before = body[max(0, m.start() - 12):m.start()]
        if _REFERENCE.search(before) or _GOAL.search(before):
            continue
        digits = m.group('num').replace(',', '')
        decimals = len(digits.split('.')[1]) if '.' in digits else 0
        exp = int(m.group('exp') or m.group('pow') or 0)
        value = float(digits) * 10.0 ** exp
        out.append(Quoted(m.group(0).strip(), value, 10.0 ** (exp - decimals), bool(m.group('pct'))))
    return out


_ANY_NUMBER = re.compile(r'\d+(?:,\d{3})*(?:\.\d*)?(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?')


def file_numbers(path):
    """Every number a result file holds: JSON values and numbers inside its strings, or a text file's numbers."""
    with open(path) as f:
        text = f.read()
    values = []
    if path.endswith('.json'):
        def walk(v):
            if isinstance(v, bool):
                return
            if isinstance(v, (int, float)):
                values.append(float(v))
            elif isinstance(v, str):
                values.extend(_text_numbers(v))
            elif isinstance(v, dict):
                for k, x in v.items():
                    values.extend(_text_numbers(k))
                    walk(x)
            elif isinstance(v, list):
                for x in v:
                    walk(x)
        walk(json.loads(text))
    else:
        values.extend(_text_numbers(text))
    return values


# provenance, not results: git commit hashes (hex with a letter) and ISO dates/times
_PROVENANCE = re.compile(r'\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}\b'
                         r'|\d{4}-\d{2}-\d{2}(?:[T ]\d{2}:\d{2}(?::\d{2})?(?:[+-]\d{2}:\d{2}|Z)?)?')


def _text_numbers(text):
    """The numbers in a text, without the digits of commit hashes and dates (a page quoting 63 must
    not match a revision 9ee63fa)."""
    text = _PROVENANCE.sub(' ', text)
    out = []
    for tok in _ANY_NUMBER.findall(text):
        try:
            out.append(float(tok.replace(',', '')))
        except ValueError:
            pass
    return out


def sections(markdown):
    """[(heading, body, declared result files)] for each heading of a markdown page."""
    parts = re.split(r'(?m)^(#{1,6} .*)$', markdown)
    out = [('(top)', parts[0], _declared(parts[0]))] if parts[0].strip() else []
    for i in range(1, len(parts), 2):
        body = parts[i + 1] if i + 1 < len(parts) else ''
        out.append((parts[i].strip(), body, _declared(body)))
    return out


def _declared(body):
    return [p for m in DECLARATION.finditer(body) for p in m.group(1).split()]


def check_page(path, root=None, require_declarations=False):
    """Check a page under the convention: returns (sections checked, problems); problems are strings.

    ``require_declarations``: a section that quotes numbers without declaring a result file is a
    problem (a strict page: every figure backed by a file); otherwise such a section is skipped.
    """
    root = root or os.path.dirname(os.path.abspath(path))
    with open(path) as f:
        page = f.read()
    checked, problems = 0, []
    for heading, body, files in sections(page):
        if not files:
            quoted = quoted_numbers(body) if require_declarations else []
            if quoted:
                shown = ', '.join(q.text for q in quoted[:5]) + (', ...' if len(quoted) > 5 else '')
                problems.append(f'{heading}: quotes {len(quoted)} numbers ({shown}) but declares no result file')
            continue
        checked += 1
        values = []
        for rel in files:
            full = os.path.join(root, rel)
            if not os.path.isfile(full):
                problems.append(f'{heading}: result file {rel} does not exist')
                continue
            values.extend(file_numbers(full))
        for q in quoted_numbers(body):
            if not any(q.matches(v) for v in values):
                problems.append(f'{heading}: {q.text} is in none of {", ".join(files)}')
    return checked, problems
