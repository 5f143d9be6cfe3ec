"""Predict a gravel reselection's set ratios from the shipped study and the candidates' runs.

    python bench/gravel_reselection_prediction.py [shapes/candidate_runs.jsonl] [candidates per slot]

Fits each kept shape's pooled log(median f / f_cfg) of the reference study
(docs/studies/table1_paper.json: the mean of its diffuse and specular values) against
its log pooled standard spin, then chooses gravel's candidates to match the
kept clay and fragments' four runs (library.select_matching_runs; candidates
outside gravel's declared ranges excluded) and predicts the three sets' mean
log ratio, each relative to their average. A prediction, not a study: the
study decides (docs/studies/shape_selection_experiment.md).
"""
import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
import numpy as np
from scipy.stats import spearmanr
from meteorot_ros.shape_library import candidate_runs as cr, library
from meteorot_ros.shape_library.standard_spin import STANDARD_RUNS, pooled_standard_spin
path = sys.argv[1] if len(sys.argv) > 1 else ROOT / 'shapes' / 'candidate_runs.jsonl'
N = int(sys.argv[2]) if len(sys.argv) > 2 else 4
recs = cr.read_candidate_runs(path)
man = json.load(open(ROOT / 'shapes' / 'manifest.json'))
kept = {(r['set'], int(r['name'][-2:]) - 1): int(r['candidate']) for r in man['shapes']}
paper = json.load(open(ROOT / 'docs' / 'table1_paper.json'))['shapes']
names = [r.name for r in STANDARD_RUNS]; w = np.array([r.weight for r in STANDARD_RUNS])
xs, ys, sets = [], [], []
for (s, i), c in kept.items():
    if (s, i, c) not in recs: continue
    n = f"{s}_{i+1:02d}"
    y = 0.5 * (math.log(paper['diffuse']['shapes'][n][0]) + math.log(paper['specular']['shapes'][n][0]))
    xs.append(math.log(recs[(s, i, c)]['pooled_standard_spin'])); ys.append(y); sets.append(s)
xs, ys, sets = np.array(xs), np.array(ys), np.array(sets)
b, a = np.polyfit(xs, ys, 1); res = ys - (a + b * xs)
print(f"kept measured {len(xs)}; Spearman {spearmanr(xs, ys)[0]:.3f}; R2 {1 - res.var() / ys.var():.3f}; slope {b:.3f}")
for s in ('clay', 'fragments', 'gravel'):
    m = sets == s
    if m.any(): print(f"  {s}: mean log S {xs[m].mean():+.3f}, mean y {ys[m].mean():+.3f}, offset {res[m].mean():+.3f}")
# gravel reselection
ref = np.array([[recs[(s, i, c)]['runs'][n] for n in names] for (s, i), c in kept.items() if s != 'gravel' and (s, i, c) in recs])
if len(ref) < 24: sys.exit(f"reference incomplete: {len(ref)}")
cand = np.full((12, N, 4), np.nan)
for i in range(12):
    for c in range(N):
        r = recs.get(('gravel', i, c))
        if r is None: continue
        if cr.candidate_range_violations('gravel', i, c): print('  out of range: gravel', i, c); continue
        cand[i, c] = [r['runs'][n] for n in names]
chosen = library.select_matching_runs(ref, cand, w)
logS = np.array([math.log(pooled_standard_spin(dict(zip(names, cand[i, c])))) for i, c in enumerate(chosen)])
print("chosen gravel candidates", chosen, "(kept:", [kept[('gravel', i)] for i in range(12)], ")")
print(f"gravel mean log S: kept {xs[sets == 'gravel'].mean():+.3f} -> chosen {logS.mean():+.3f}")
refS = np.array([math.log(pooled_standard_spin(dict(zip(names, r)))) for r in ref])
print(f"reference mean log S {refS.mean():+.3f}; per-run set mean log: ref {np.log(ref).mean(0).round(3)}, gravel chosen {np.log(cand[np.arange(12), chosen]).mean(0).round(3)}")
off_g = res[sets == 'gravel'].mean()
yg = (a + b * logS).mean() + off_g
yc = ys[sets == 'clay'].mean(); yf = ys[sets == 'fragments'].mean()
mean = (yc + yf + yg) / 3
print("predicted set ratio (relative to the mean of three sets, log mean):",
      {k: round(math.exp(v - mean), 3) for k, v in (('clay', yc), ('fragments', yf), ('gravel', yg))})
print("shipped (same measure):", {s: round(math.exp(ys[sets == s].mean() - ys.mean()), 3) for s in ('clay', 'fragments', 'gravel')})
