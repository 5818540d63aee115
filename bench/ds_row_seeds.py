"""The DS row's reduction per seed, from the committed runs of ``bench/ds_row_llm.py`` (no new runs).

Seed 0's runs with and without symmetries are in one file (``ds_row_llm.json``); seeds 1
and 2 ran them separately (``ds_row_llm_seedN.json``, ``ds_row_llm_without_seedN.json``).
For each seed and measure (hold, stiff, open loop): the first checkpoint from which both of
the paper's errors stay met (reach and stay), with and without symmetries, and the factor at
those errors (``isl_ros.reduction``: "not reached" and no factor where a run never gets there).
Writes ``bench/results/ds_row_llm_seeds.{json,md}``.

    python bench/ds_row_seeds.py
"""
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, '..'))

import ds_row_llm as ds  # noqa: E402
from isl_ros.results import write_result  # noqa: E402

RES = os.path.join(HERE, 'results')
FLOOR = 0.2          # ds_row_llm's --stiffness-floor default, used by every committed run
FILES = {0: ('ds_row_llm.json', 'ds_row_llm.json'),
         1: ('ds_row_llm_seed1.json', 'ds_row_llm_without_seed1.json'),
         2: ('ds_row_llm_seed2.json', 'ds_row_llm_without_seed2.json')}


def checkpoints(name, label):
    with open(os.path.join(RES, name)) as f:
        return dict(json.load(f)['runs'])[label]


def main():
    rows, lines = [], ['| seed | measure | with: from | without: from | samples with / without | factor |',
                       '|---|---|---|---|---|---|']
    for seed, (fw, fo) in FILES.items():
        with_, without = checkpoints(fw, 'with symmetries'), checkpoints(fo, 'without symmetries')
        cap_with, cap_without = max(r['n'] for r in with_), max(r['n'] for r in without)
        for measure in ('hold', 'stiff', 'open loop'):
            a, b = ds.first_reaching(with_, measure, FLOOR), ds.first_reaching(without, measure, FLOOR)
            text = ds.reduction_text(a, b, cap_without, cap_with)
            rows.append({'seed': seed, 'measure': measure, 'with_from': a, 'without_from': b,
                         'samples_with': cap_with, 'samples_without': cap_without, 'factor_text': text})
            lines.append(f'| {seed} | {measure} | {a or "never"} | {b or "never"} | {cap_with} / {cap_without} | '
                         f'{text} |')
    table = '\n'.join(lines)
    print(table)
    write_result(os.path.join(RES, 'ds_row_llm_seeds'), {'stiffness_floor': FLOOR, 'files': FILES}, rows,
                 title='The DS row with the LLM: reduction per seed (from the committed ds_row_llm runs)',
                 table=table)


if __name__ == '__main__':
    main()
