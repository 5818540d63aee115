"""Result files (one writer) and the check that each number a page quotes is in its result file."""
import json
import os

import pytest

from isl_ros import results

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_writer_records_metrics_rows_command_revision_machine_date(tmp_path):
    js, md = results.write_result(tmp_path / 'sub' / 'r', {'task_rmse_m': 1.0712e-4, 'nan': float('nan'),
                                                           'nested': {'n': 25}},
                                  [{'seed': 0, 'samples': 40000}, {'seed': 1, 'samples': 60000}],
                                  command='python bench/x.py --seed 0', title='T')
    doc = results.read_result(js)
    assert doc['metrics'] == {'task_rmse_m': 1.0712e-4, 'nan': None, 'nested': {'n': 25}}
    assert doc['rows'][1] == {'seed': 1, 'samples': 60000} and doc['command'] == 'python bench/x.py --seed 0'
    assert len(doc['revision']) == 40 and doc['dirty'] in (True, False)
    assert doc['machine']['cores'] == os.cpu_count() and doc['machine']['python'] and doc['date'][:2] == '20'
    text = open(md).read()
    assert '| nested.n | 25 |' in text and '| 1 | 60000 |' in text and '`python bench/x.py --seed 0`' in text
    with pytest.raises(ValueError):
        (tmp_path / 'bad.json').write_text(json.dumps({'metrics': {}}))
        results.read_result(tmp_path / 'bad.json')


def test_command_line_is_what_a_person_types():
    assert results.command_line(['bench/table1.py', '--rows', '2r_6x3']).endswith('--rows 2r_6x3')
    assert "'a b'" in results.command_line(['x.py', 'a b'])


def _page(tmp_path, body, metrics):
    results.write_result(tmp_path / 'res', metrics, command='python bench/x.py')
    page = tmp_path / 'PAGE.md'
    page.write_text('# Title\n\nintro 12345 not checked\n\n## 1. A section\n\n<!-- results: res.json -->\n'
                    + body + '\n## 2. Next\n\nunchecked 999\n')
    return results.check_page(str(page))


def test_page_check_tolerates_formatting_but_not_other_values(tmp_path):
    m = {'train_m': 0.00010712, 'samples': 40000, 'factor': 12.34, 'coverage': 0.621}
    ok = ('| row | error |\n|---|---|\n| 2r_6x3 ✓ | 1.07e-4 |\n\nAlso 0.000107 m and 1.1e-04 m, 40,000 samples '
          '(`--max-samples 99999` is a command), 12.3× fewer, 62 % of the BCTS, see Alg. 3 and section 2.5, '
          'on the 2R.\n')
    checked, problems = _page(tmp_path, ok, m)
    assert checked == 1 and problems == []
    for wrong in ('1.2e-4', '0.000108', '40,500', '12.4×', '63 %'):
        checked, problems = _page(tmp_path, f'The error is {wrong} here.\n', m)
        assert len(problems) == 1 and wrong.rstrip('×% ') in problems[0], wrong


def test_page_check_names_a_missing_result_file(tmp_path):
    page = tmp_path / 'P.md'
    page.write_text('## S\n<!-- results: nowhere.json -->\n1.5 mm\n')
    checked, problems = results.check_page(str(page))
    assert checked == 1 and any('does not exist' in p for p in problems)


def test_strict_page_check_fails_a_section_that_quotes_numbers_without_a_declaration(tmp_path):
    page = tmp_path / 'P.md'
    page.write_text('# P\n\nNo numbers here.\n\n## Measured\n\nThe rate is 1218 samples/s.\n\n## Words\n\n'
                    'Run 2026-12-16T16:50:54+00:00 (2026-12-16, 16:44-17:10 UTC), goal 1.3x, goal < 2 s.\n')
    assert results.check_page(str(page)) == (0, [])                  # the lenient check skips them
    checked, problems = results.check_page(str(page), require_declarations=True)
    assert checked == 0 and len(problems) == 1
    assert problems[0].startswith('## Measured: quotes 1 numbers (1218)') and 'declares no result file' in problems[0]


def test_dates_times_and_goals_are_not_results_but_the_figures_beside_them_are(tmp_path):
    text = 'On 2026-12-16 at 16:44 UTC: goal 1.3x, measured 2.45; goal: 0 crashes, 3 crashes; 12:30 later.'
    assert [q.text for q in results.quoted_numbers(text)] == ['2.45', '3', '12', '30']
    refs = 'ROS 2 and Python 3.11, see `EXPERIMENTS.md` 4.3 and BENCHMARKS.md 2.1, `bench/x.py` 7.5 ms.'
    assert [q.text for q in results.quoted_numbers(refs)] == ['7.5']


def _run_all():
    import importlib.util
    spec = importlib.util.spec_from_file_location('run_all', os.path.join(ROOT, 'bench', 'run_all.py'))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_benchmarks_md_is_exactly_what_the_collector_writes():
    """BENCHMARKS.md is regenerated, never hand-edited: `python bench/run_all.py --collect` rebuilds it
    byte for byte from bench/results/ and bench/notes/ (edit those, then collect)."""
    with open(os.path.join(ROOT, 'BENCHMARKS.md')) as f:
        page = f.read()
    assert page == _run_all().collect(), 'BENCHMARKS.md is stale: run python bench/run_all.py --collect'


def test_collector_declares_every_heading_of_a_result_and_nests_it(tmp_path):
    run_all = _run_all()
    (tmp_path / 'r.md').write_text('# Title\n\nrate 12\n\n## Sub\n\n| a |\n|---|\n| 3 |\n')
    (tmp_path / 'r.json').write_text('{}')
    (tmp_path / 'pre.md').write_text('A preface.\n')
    (tmp_path / 'n.md').write_text('## Notes\n\n<!-- results: x.json -->\nsee above\n')
    text = run_all.collect([run_all.Notes('n.md'), run_all.Result('r.md', level=3, preface='pre.md')],
                           results=str(tmp_path), notes=str(tmp_path))
    decl = '<!-- results: bench/results/r.md bench/results/r.json -->'
    assert text == ('## Notes\n\n<!-- results: x.json -->\nsee above\n\n### Title\n\n' + decl + '\n\nA preface.\n\n'
                    'rate 12\n\n#### Sub\n\n' + decl + '\n\n| a |\n|---|\n| 3 |\n')


@pytest.mark.parametrize('page', ['BENCHMARKS.md', 'README.md', 'EXPERIMENTS.md'])
def test_every_number_quoted_in_a_strict_page_is_in_its_declared_result_files(page):
    """Issue 11, "every figure backed by a file": every section of BENCHMARKS.md, README.md and
    EXPERIMENTS.md that quotes a number declares its result files, and each number is in them."""
    checked, problems = results.check_page(os.path.join(ROOT, page), root=ROOT, require_declarations=True)
    assert checked > 0 and not problems, '\n'.join(problems)


def test_commit_hashes_and_dates_in_a_result_file_are_not_numbers_it_holds(tmp_path):
    """A page's "63 %" must not match the digits of a revision 9ee63fa... or of a date; a page's
    date at the end of a sentence is not a quoted number either."""
    f = tmp_path / 'r.json'
    f.write_text(json.dumps({'revision': '9ee63fa91f21966d9ffd9d7dd956e3a2733a5fc6',
                             'date': '2026-12-16T20:27:05+00:00', 'metrics': {'coverage': 0.621, 'n': 1234567}}))
    values = results.file_numbers(str(f))
    assert 63.0 not in values and 2026.0 not in values and 27.0 not in values
    assert 0.621 in values and 1234567.0 in values
    assert [q.text for q in results.quoted_numbers('Rerun from 2026-12-13 to 2026-12-16.  It met 62 %.')] == ['62 %']
