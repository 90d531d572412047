"""ETH/UCY leave-one-scene-out from the fold checkpoints of a `pairint cv stage1 data=eth_ucy features.set=ground`
run (its refit's threshold sweep over 500k pairs is slow; this scores the folds directly): each scene
scored by the model that did not see it, probabilities Platt-calibrated on the other scenes' out-of-fold
predictions, smoothed over 1.2 s, thresholded at 0.5 (a calibrated probability's own threshold)."""
import glob
import json
import sys

import numpy as np
from pairint.data.pair_table import PairTable
from pairint.models.checkpoints import load_stage1
from pairint.models.temporal_smoothing import causal_pair_smoothing
from pairint.tasks.calibration import cross_fitted
from pairint.tasks.metrics import GroupEvaluator, pair_scores

# usage: python scripts/eth_ucy_loso_from_folds.py CACHE_DIR CV_OUT (the cv run's cache.dir and out=)
cache, cv_out = sys.argv[1], sys.argv[2]
t = PairTable.load(glob.glob(f'{cache}/eth_ucy/stage1-*/_dev.0of1.npz')[0])
raw = np.zeros(len(t))
for si, name in enumerate(t.scene_names):
    m = load_stage1(f'{cv_out}/folds/{name}/checkpoints/best.ckpt')
    rows = t.scene == si
    raw[rows] = m.raw_proba(t.x[rows])
prob = cross_fitted(raw, t.interacting, t.scene, 'platt')
prob = causal_pair_smoothing(t.scene, t.extras['time'], t.track_a, t.track_b, prob, 1.2)
out = {}
for si, name in enumerate(t.scene_names):
    s = t.subset(t.scene == si)
    p = prob[t.scene == si]
    ev = GroupEvaluator(s.frame_keys(), s.track_a, s.track_b, s.interacting)
    out[name] = {**{k: round(v, 3) for k, v in ev.correctness(p >= 0.5).items()},
                 'pair_f1': round(pair_scores(p, s.interacting, 0.5)['pair_f1'], 3), 'frames': len(ev.frames)}
    print(name, out[name], flush=True)
json.dump(out, open(f'{cv_out}/loso_from_folds.json', 'w'), indent=1)
