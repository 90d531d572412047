"""The pair-table DataModules: batched fetching gives the rows the sampler drew, in its order."""

from __future__ import annotations

import numpy as np
import torch

from pairint.data.pair_table import PairTable
from pairint.training.datamodules import Stage1DataModule


def table(n: int, seed: int) -> PairTable:
    rng = np.random.default_rng(seed)
    x = np.column_stack([np.arange(n, dtype=np.float32), rng.normal(size=n).astype(np.float32)])
    y = (rng.random(n) < 0.2).astype(np.int64)
    z = np.zeros(n, dtype=np.int64)
    return PairTable(x=x, interacting=y, type=z - 1, scene=z, frame=np.arange(n), track_a=z, track_b=z + 1,
                     feature_names=["row", "noise"], scene_names=["s"])


def test_weighted_batches_hold_the_sampled_rows_with_their_labels():
    train, val = table(1000, 0), table(300, 1)
    dm = Stage1DataModule({"train": train, "val": val}.__getitem__, batch_size=128, weighted_sampling=True, seed=3)
    dm.setup()
    loader = dm.train_dataloader()
    twin = Stage1DataModule({"train": train, "val": val}.__getitem__, batch_size=128, weighted_sampling=True, seed=3)
    drawn = list(iter(twin.train_dataloader().sampler))  # a fresh sampler of the same seed draws the same rows
    rows, labels = [], []
    for x, y in loader:
        assert x.shape[1] == 2 and x.dtype == torch.float32 and y.dtype == torch.long and len(x) == len(y) <= 128
        rows.append(x[:, 0].long())
        labels.append(y)
    rows = torch.cat(rows).numpy()
    np.testing.assert_array_equal(rows, drawn)  # the sampler's draws, in order (same seed, same draws)
    np.testing.assert_array_equal(torch.cat(labels).numpy(), train.interacting[rows])
    assert 0.35 < train.interacting[rows].mean() < 0.65  # class-balanced although only 20% are positive
    (xv, yv), = list(dm.val_dataloader())
    np.testing.assert_array_equal(xv[:, 0].long().numpy(), np.arange(300))
    np.testing.assert_array_equal(yv.numpy(), val.interacting)
