"""The campaign's summary says what a reader needs: outcomes counted separately, worst cases
chosen to be informative, no 'nan' anywhere (hand-made rows, and a small campaign's summary)."""
import math
import os

import pandas as pd
import yaml

from pftc_ros.campaign.report import OUTCOMES, outcomes, worst_cases
from pftc_ros.cli.campaign import main


def _row(ctl, sample, cls, *, in_domain=True, returned=True, survived=True, ratio=0.5,
         covered=False, dev=0.01, lost_at=math.nan):
    return {'controller': ctl, 'sample': sample, 'fault_class': cls, 'in_domain': in_domain,
            'returned': returned, 'survived': survived, 'peak_ratio': ratio, 'covered': covered,
            'peak_dev_alpha': dev, 'lost_at': lost_at}


def test_outcomes_are_counted_separately():
    df = pd.DataFrame([_row('a', 0, 'x'), _row('a', 1, 'x', survived=False),
                       _row('a', 2, 'x', survived=False, returned=False),
                       _row('a', 3, 'x', survived=False, returned=False, in_domain=False,
                            lost_at=0.1)])
    assert list(outcomes(df)) == list(OUTCOMES)


def test_worst_cases_are_informative():
    df = pd.DataFrame([
        _row('a', 0, 'hardover', in_domain=False, survived=False, returned=False, lost_at=0.0),
        _row('a', 1, 'hardover', in_domain=False, survived=False, returned=False, lost_at=3.2),
        _row('a', 2, 'outage', covered=True, ratio=0.9),
        _row('a', 3, 'outage', covered=True, ratio=0.7, dev=0.05),
        _row('a', 4, 'outage', survived=False, dev=0.2),
        _row('b', 0, 'outage', covered=True, ratio=math.nan),
    ])
    picks = {(r.controller, int(r['sample'])): why for r, why in worst_cases(df)}
    assert picks[('a', 2)].startswith('worst covered run')
    assert picks[('a', 3)].startswith('worst survivor')
    assert picks[('a', 4)] == 'outage: the largest alpha deviation flown'
    assert picks[('a', 1)] == 'hardover: lost latest'         # not the hardover lost at t = 0
    assert ('a', 0) not in picks
    assert not any(k[0] == 'b' and v.startswith('worst covered') for k, v in picks.items())


def test_a_small_campaigns_summary(tmp_path, config_dir):
    data = yaml.safe_load((config_dir / 'campaigns' / 'faults.yaml').read_text())
    base = str(config_dir / 'campaigns')
    data['model'] = os.path.join(base, data['model'])
    data['aero_schedule'] = os.path.join(base, data['aero_schedule'])
    data['controllers'] = [os.path.join(base, c) for c in data['controllers']]
    data.update(name='summary', samples=12, chunk_size=6)
    data['run']['duration'] = 3.0
    data['uncertainty']['kind'] = 'none'
    data['faults']['onset'] = {'uniform': [0.5, 2.0]}
    data['faults']['duration'] = {'uniform': [0.2, 1.0]}
    data['manoeuvre']['start'] = {'uniform': [0.2, 0.5]}
    data['manoeuvre']['width'] = {'uniform': [0.3, 1.0]}
    data['score']['return_within'] = 1.0
    cfg = tmp_path / 'c.yaml'
    cfg.write_text(yaml.safe_dump(data))
    out = tmp_path / 'out'
    assert main([str(cfg), '--direct', '-q', '--output-dir', str(out)]) == 0
    text = (out / 'campaign_summary' / 'summary.md').read_text()
    assert 'nan' not in text.lower().replace('nanoseconds', '')
    assert '## Outcomes per controller' in text
    for k in OUTCOMES:
        assert k in text
    assert '--replay' in text and f'--output-dir {out}' in text
    assert (out / 'campaign_summary' / 'figures' / 'survival_matrix.png').stat().st_size > 1000
