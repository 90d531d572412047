"""The pair-table DataModules: batched fetching gives the rows the sampler drew, in its order."""

from __future__ import annotations

import numpy as np
import torch

from pairint.data.pair_table import PairTable
import pytest
from omegaconf import OmegaConf

from pairint.config import ConfigError
from pairint.data.readers.mix import dataset_weights
from pairint.training.datamodules import PairTableDataModule, Stage1DataModule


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


@pytest.mark.parametrize("weighted", [True, False])
def test_no_training_batch_holds_a_single_row(weighted):
    # BatchNorm (Stage 2's networks) cannot train on one row: 193 rows at 64 a batch would leave one
    train, val = table(193, 0), table(50, 1)
    dm = PairTableDataModule({"train": train, "val": val}.__getitem__, lambda t: (torch.as_tensor(t.x),),
                             lambda t: t.interacting, batch_size=64, weighted_sampling=weighted, seed=3)
    dm.setup()
    sizes = [len(x) for x, _ in dm.train_dataloader()]
    assert sizes == [64, 64, 64]
    dm = PairTableDataModule({"train": table(194, 0), "val": val}.__getitem__, lambda t: (torch.as_tensor(t.x),),
                             lambda t: t.interacting, batch_size=64, weighted_sampling=weighted, seed=3)
    dm.setup()
    assert [len(x) for x, _ in dm.train_dataloader()] == [64, 64, 64, 2]  # two rows are a batch


def test_stage2_mix_weights_are_their_own_and_all_or_none():
    mix = OmegaConf.create({"components": {"demo": {"weight": 1.0}, "caviar": {"weight": 3.0}}})
    assert dataset_weights(mix, 1) == {"demo": 1.0, "caviar": 3.0}
    assert dataset_weights(mix, 2) is None  # Stage 2: in proportion to the typed pairs
    mix.components.demo.stage2_weight = 2.0
    with pytest.raises(ConfigError, match=r"stage2_weight is set for \['demo'\] but not for \['caviar'\]"):
        dataset_weights(mix, 2)
    mix.components.caviar.stage2_weight = 1.0
    assert dataset_weights(mix, 2) == {"demo": 2.0, "caviar": 1.0}


def test_stage2_weights_on_some_components_only_are_said_by_check(capsys):
    from pairint.cli import main

    assert main(["train", "stage2", "--check", "data=mix", "data.components.demo.stage2_weight=2"]) == 2
    assert "stage2_weight is set for ['demo'] but not for ['caviar']" in capsys.readouterr().err


def test_mix_weights_that_are_not_numbers_at_least_0_are_said_by_check(capsys):
    from pairint.cli import main

    for stage, key, value, said in (("stage1", "weight", "-1", "data.components.demo.weight=-1: must be a number >= 0"),
                                    ("stage1", "weight", "heavy", "data.components.demo.weight expects a number"),
                                    ("stage1", "weight", "null", "data.components.demo.weight=None"),
                                    ("stage2", "stage2_weight", "nan", "stage2_weight=nan: must be a number >= 0")):
        other = [f"data.components.caviar.{key}=1"] if key == "stage2_weight" else []
        assert main(["train", stage, "--check", "data=mix", f"data.components.demo.{key}={value}", *other]) == 2
        assert said in capsys.readouterr().err, (stage, value)
    both_zero = ["data.components.demo.weight=0", "data.components.caviar.weight=0"]
    assert main(["train", "stage1", "--check", "data=mix", *both_zero]) == 2
    assert "every component's weight is 0" in capsys.readouterr().err


@pytest.mark.parametrize("kind", ["weighted", "shuffled"])
def test_a_sampler_set_to_epoch_k_draws_what_an_uninterrupted_one_draws_there(kind):
    # a resumed run's new sampler: set_epoch(k) catches up with the k epochs it did not draw; a fresh one draws
    # exactly what torch's own sampler with that generator draws
    from torch.utils.data import RandomSampler, WeightedRandomSampler

    from pairint.training.datamodules import EpochAwareRandomSampler, EpochAwareWeightedSampler

    def make(aware: bool):
        g = torch.Generator().manual_seed(7)
        if kind == "weighted":
            cls = EpochAwareWeightedSampler if aware else WeightedRandomSampler
            return cls(torch.rand(50, generator=torch.Generator().manual_seed(1)).double(), 50, generator=g)
        return (EpochAwareRandomSampler if aware else RandomSampler)(range(50), generator=g)

    plain, straight = make(False), make(True)
    epochs = []
    for e in range(4):
        straight.set_epoch(e)
        epochs.append(list(straight))
    assert epochs == [list(plain) for _ in range(4)]  # unchanged draws for a run that never stops
    resumed = make(True)
    resumed.set_epoch(3)
    assert list(resumed) == epochs[3] and epochs[3] != epochs[2]
