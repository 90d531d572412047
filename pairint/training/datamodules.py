"""LightningDataModules over cached pair tables, with class-balanced weighted sampling."""

from __future__ import annotations

import logging

import lightning as L
import numpy as np
import torch
from omegaconf import DictConfig
from torch.utils.data import DataLoader, RandomSampler, TensorDataset, WeightedRandomSampler

from pairint.data.pair_table import PairTable
from pairint.data.readers.mix import dataset_weights

log = logging.getLogger(__name__)


def mix_weights(cfg: DictConfig, stage: int) -> dict[str, float] | None:
    """The datasets' shares of a stage's training draws under ``data=mix`` (None for one dataset, or for
    Stage 2 without ``stage2_weight``s). Shares need the weighted sampler: without it, a warning."""
    if not cfg.data.get("components"):
        return None
    weights = dataset_weights(cfg.data, stage)
    if weights and not bool(cfg.sampler.weighted):
        log.warning("data=mix: sampler.weighted=false draws every row alike; the datasets' weights %s are not "
                    "applied", weights)
    return weights


class _EpochAware:
    """A sampler whose epoch-``k`` order is the same whether the run went straight there or resumed there: the
    Trainer's ``set_epoch(k)`` (Lightning calls it before each training epoch) first draws, and throws away,
    the orders of the epochs this sampler has not drawn yet (a resumed run's first ``k``), so its generator
    stands where an uninterrupted run's would. A fresh run draws exactly what it drew before the method
    existed."""

    _epochs_drawn = 0  # the epochs' orders this sampler has drawn so far

    def set_epoch(self, epoch: int) -> None:
        while self._epochs_drawn < int(epoch):
            for _ in super().__iter__():
                pass
            self._epochs_drawn += 1

    def __iter__(self):
        self._epochs_drawn += 1
        return super().__iter__()


class EpochAwareWeightedSampler(_EpochAware, WeightedRandomSampler):
    """WeightedRandomSampler that resumes at the epoch's own draws (:class:`_EpochAware`)."""


class EpochAwareRandomSampler(_EpochAware, RandomSampler):
    """RandomSampler (shuffling) that resumes at the epoch's own order (:class:`_EpochAware`)."""


def balanced_sampler(labels: np.ndarray, seed: int, groups: np.ndarray | None = None,
                     group_weights: np.ndarray | None = None) -> WeightedRandomSampler:
    """Each sample drawn with probability 1 / count(its class): classes come out balanced on average. With
    ``groups`` (a dataset index per row) and ``group_weights`` (one per dataset), classes are balanced within
    each dataset and dataset g gets the share group_weights[g] / sum of the draws."""
    labels = np.asarray(labels, dtype=np.int64)
    if groups is None:
        weights = 1.0 / np.bincount(labels)[labels]
    else:
        groups = np.asarray(groups, dtype=np.int64)
        gw = np.asarray(group_weights, dtype=np.float64)
        present = np.unique(groups)
        weights = np.zeros(len(labels))
        for g in present:
            rows = groups == g
            counts = np.bincount(labels[rows])
            n_classes = int((counts > 0).sum())
            weights[rows] = gw[g] / (n_classes * counts[labels[rows]])
        weights /= weights.sum()
    g = torch.Generator().manual_seed(seed)
    return EpochAwareWeightedSampler(torch.as_tensor(weights, dtype=torch.double), num_samples=len(labels),
                                     replacement=True, generator=g)


class BatchedTensorDataset(TensorDataset):
    """A TensorDataset that hands the loader a whole batch by one index per tensor (``__getitems__``): the
    default path indexes and re-stacks every row in Python, which made small-network epochs take tens of
    seconds on CPU. The batches and their order are the same."""

    def __getitems__(self, indices) -> tuple[torch.Tensor, ...]:
        index = torch.as_tensor(indices, dtype=torch.long)
        return tuple(t[index] for t in self.tensors)


def keep_batch(batch):
    """The collate function of a BatchedTensorDataset: its batch is already stacked."""
    return batch


class PairTableDataModule(L.LightningDataModule):
    """Train/val loaders over tables produced by ``table_fn(split) -> (PairTable, tensors, labels)``.

    ``tensors_fn(table)`` turns a table into the tensors of one sample (features, and for Stage 2 appearance
    features) and ``labels_fn(table)`` into class labels; the tables themselves come from the cache.
    """

    def __init__(self, table_fn, tensors_fn, labels_fn, batch_size: int = 256, weighted_sampling: bool = True,
                 seed: int = 42, num_workers: int = 0, dataset_weights: dict[str, float] | None = None):
        super().__init__()
        # data=mix: scene names are DATASET/SCENE and each dataset gets its configured share of the draws
        self.dataset_weights = dataset_weights
        self.table_fn, self.tensors_fn, self.labels_fn = table_fn, tensors_fn, labels_fn
        self.batch_size, self.weighted_sampling, self.seed, self.num_workers = batch_size, weighted_sampling, seed, num_workers
        self.tables: dict[str, PairTable] = {}

    def table(self, split: str) -> PairTable:
        if split not in self.tables:
            self.tables[split] = self.table_fn(split)
        return self.tables[split]

    def dataset(self, split: str) -> BatchedTensorDataset:
        t = self.table(split)
        return BatchedTensorDataset(*self.tensors_fn(t), torch.as_tensor(self.labels_fn(t), dtype=torch.long))

    def setup(self, stage: str | None = None) -> None:
        self.table("train")
        self.table("val")

    def train_dataloader(self):
        ds = self.dataset("train")
        labels = self.labels_fn(self.table("train"))
        # a last batch of one row: BatchNorm cannot train on it (Stage 2's networks), and one row is no step
        drop_last = len(ds) > self.batch_size and len(ds) % self.batch_size == 1
        if self.weighted_sampling:
            groups, group_weights = self._dataset_groups(self.table("train"))
            return DataLoader(ds, batch_size=self.batch_size,
                              sampler=balanced_sampler(labels, self.seed, groups, group_weights),
                              num_workers=self.num_workers, collate_fn=keep_batch, drop_last=drop_last)
        g = torch.Generator().manual_seed(self.seed)  # what shuffle=True with this generator draws
        return DataLoader(ds, batch_size=self.batch_size, sampler=EpochAwareRandomSampler(ds, generator=g),
                          num_workers=self.num_workers, collate_fn=keep_batch, drop_last=drop_last)

    def _dataset_groups(self, table: PairTable) -> tuple[np.ndarray | None, np.ndarray | None]:
        if not self.dataset_weights:
            return None, None
        names = list(self.dataset_weights)
        of_scene = np.array([names.index(n.split("/", 1)[0]) if n.split("/", 1)[0] in names else -1
                             for n in table.scene_names], dtype=np.int64)
        if (of_scene < 0).any():
            raise ValueError(f"dataset weights {names}: scenes {[n for n, g in zip(table.scene_names, of_scene) if g < 0][:3]} "
                             "belong to none of them")
        present = sorted({names[g] for g in np.unique(of_scene[table.scene])})
        if not any(self.dataset_weights[n] > 0 for n in present):  # 0 / 0 draws: torch's "invalid multinomial"
            raise ValueError(f"data=mix: the training rows come from {present} only, all weighted 0 "
                             f"({ {n: self.dataset_weights[n] for n in names} }); give one of them a weight > 0 "
                             "(data.components.NAME.weight, or stage2_weight for Stage 2)")
        return of_scene[table.scene], np.array([self.dataset_weights[n] for n in names])

    def val_dataloader(self):
        return DataLoader(self.dataset("val"), batch_size=4096, num_workers=self.num_workers, collate_fn=keep_batch)


class Stage1DataModule(PairTableDataModule):
    """Stage 1: all pairs, label = interacting."""

    def __init__(self, table_fn, batch_size: int = 256, weighted_sampling: bool = True, seed: int = 42,
                 dataset_weights: dict[str, float] | None = None):
        super().__init__(table_fn, lambda t: (torch.as_tensor(t.x),), lambda t: t.interacting,
                         batch_size, weighted_sampling, seed, dataset_weights=dataset_weights)
