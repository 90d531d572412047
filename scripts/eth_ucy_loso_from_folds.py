"""ETH/UCY leave-one-scene-out from the fold checkpoints of a `pairint cv stage1 data=eth_ucy features.set=ground`
run (its refit's threshold sweep over 500k pairs is slow; this scores the folds directly): each scene
scored by the model that did not see it, probabilities Platt-calibrated on the other scenes' out-of-fold
predictions, smoothed over 1.2 s, thresholded at 0.5 (a calibrated probability's own threshold)."""
import json
import sys

import numpy as np
from pairint.config import load_config
from pairint.data.readers import STAGE1_TRAIN_SPLIT
from pairint.features.tables import stage1_table
from pairint.models.checkpoints import load_stage1
from pairint.models.temporal_smoothing import causal_pair_smoothing
from pairint.tasks.calibration import cross_fitted
from pairint.tasks.cv import dev_table
from pairint.tasks.metrics import GroupEvaluator, pair_scores

# usage: python scripts/eth_ucy_loso_from_folds.py CV_OUT KEY=VALUE ... (the cv run's out= and its overrides:
# the dev table is read from the cache that run wrote)
cv_out = sys.argv[1]
t = dev_table(load_config("stage1", ["selection=cv", *sys.argv[2:]]), stage1_table, STAGE1_TRAIN_SPLIT)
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
