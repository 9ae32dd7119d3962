"""Training the paper's image networks with PyTorch Lightning 2: their LightningModule and DataModule.

The paper's recipe: one network per output (RGB with MSE on rgb / 255, depth with L1 on mm / 430 over
the pixels the camera has a reading for), Adam at 1e-3 halved at epochs 20, 50 and 100 (``MILESTONES``),
batch 32, model selection on validation IoU (at the best of the mask thresholds ``THRESHOLD_FRACTIONS``,
see ``boombox.scoring``; the run's mask rule keeps the best checkpoint's). ``foreground_weight`` (1, the
recipe, by default) weighs the training loss of the block's pixels (the label masks) that many times the
floor's, so the few pixels that carry the block's position are not drowned by the floor's; validation
losses stay unweighted.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import lightning as L
import numpy as np
import torch
import torchmetrics

from boombox.augment import Augment
from boombox.data import BoomboxData, TorchDataset
from boombox.model import EncoderDecoder
from boombox.model.paper import as_target
from boombox.scoring import THRESHOLD_FRACTIONS, Evaluator, MaskRule

#: The per-fraction sums a validation accumulates (see ``BoomboxModule``).
_SWEEP_SUMS = ("n", "iou", "localized", "centre_n", "centre_cm")
#: Milestones (epochs) at which the learning rate is halved: the authors' schedule.
MILESTONES: tuple[int, ...] = (20, 50, 100)


class BoomboxModule(L.LightningModule):
    """One network (RGB or depth) with its loss, optimizer, schedule and validation metrics.

    ``evaluator`` and ``rule`` (given by ``boombox.train.train``; not hyperparameters, so not saved) turn
    validation outputs into masks and ``boombox_rs.evaluate`` metrics; without them (a module loaded from a
    checkpoint to predict) only the loss is logged. ``rule`` holds the labels'
    midpoint thresholds; each validation scores the masks at every fraction of ``THRESHOLD_FRACTIONS``
    (``MaskRule.at_fraction``) and logs the best fraction's metrics as ``val_iou``, ``val_localization``
    and ``val_centre_cm``, the fraction as ``val_threshold_fraction`` and the midpoint's IoU as
    ``val_iou_midpoint``; ``threshold_fraction`` (saved in the checkpoints) is the latest best fraction.
    With ``foreground_weight`` above 1, ``masks`` (the data set, whose ``mask`` holds the label masks by
    sample index; not saved either) gives each training pixel its weight.
    """

    def __init__(
        self,
        *,
        target: str = "rgb",
        in_channels: int = 4,
        lr: float = 1e-3,
        milestones: Sequence[int] = MILESTONES,
        gamma: float = 0.5,
        foreground_weight: float = 1.0,
        evaluator: Evaluator | None = None,
        rule: MaskRule | None = None,
        masks: BoomboxData | None = None,
    ) -> None:
        super().__init__()
        self.save_hyperparameters(ignore=["evaluator", "rule", "masks"])
        self.target = target
        self.net = EncoderDecoder(in_channels=in_channels, target=as_target(target))
        self.evaluator = evaluator
        self.rule = rule
        self.masks = masks
        self.threshold_fraction: float | None = None
        # Per fraction: sums of IoU, localization and centre error, and the counts (synchronised under DDP).
        n = len(THRESHOLD_FRACTIONS)
        self.sweep = torch.nn.ModuleDict(
            {k: torch.nn.ModuleList(torchmetrics.SumMetric() for _ in range(n)) for k in _SWEEP_SUMS}
        )

    def _sum(self, key: str, k: int) -> torchmetrics.SumMetric:
        """The validation sum ``key`` at the ``k``-th threshold fraction (``sweep`` is a ModuleDict of
        ModuleLists, whose items are typed as any Module)."""
        metrics = self.sweep[key]
        metric = metrics[k] if isinstance(metrics, torch.nn.ModuleList) else None
        if not isinstance(metric, torchmetrics.SumMetric):
            raise TypeError(f"sweep[{key!r}][{k}] is {type(metric).__name__}, not a SumMetric")
        return metric

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """The predicted image [B, K, 128, 128] in [0, 1]."""
        return self.net(features)

    def loss(self, output: torch.Tensor, label: torch.Tensor, weight: torch.Tensor | None = None) -> torch.Tensor:
        """MSE for RGB; L1 over the pixels with a depth reading (label > 0) for depth. With ``weight``
        ([B, 1, H, W]) the weighted mean of the pixels' errors."""
        error = (output - label).square() if self.target == "rgb" else (output - label).abs()
        if weight is None:
            weight = torch.ones_like(label[:, :1])
        weight = weight.expand_as(label)
        if self.target == "depth":
            weight = weight * (label > 0)
        total = weight.sum()
        return (error * weight).sum() / total if total > 0 else (output * 0).sum()

    def pixel_weights(self, index: torch.Tensor, like: torch.Tensor) -> torch.Tensor | None:
        """The training weights [B, 1, H, W] of the samples ``index``: ``foreground_weight`` on the block's
        label pixels, 1 elsewhere; None with the recipe's weight of 1."""
        weight = float(self.hparams["foreground_weight"])
        if weight == 1.0:
            return None
        if self.masks is None:
            raise RuntimeError("a foreground weight needs the label masks: build BoomboxModule with masks=the data set")
        masks = np.stack([self.masks.mask[i] for i in index.cpu().tolist()])
        if masks.shape[1:] != tuple(like.shape[2:]):
            raise ValueError(f"label masks are {masks.shape[1:]}, the network's output {tuple(like.shape[2:])}")
        block = torch.from_numpy(masks.astype(np.float32)).to(like.device)[:, None]
        return 1.0 + (weight - 1.0) * block

    def training_step(self, batch: tuple[torch.Tensor, torch.Tensor, torch.Tensor], batch_idx: int) -> torch.Tensor:
        """One step: the (optionally foreground-weighted) loss of a batch."""
        features, label, index = batch
        output = self(features)
        loss = self.loss(output, label, self.pixel_weights(index, output))
        self.log("train_loss", loss, on_step=True, on_epoch=True, prog_bar=True, batch_size=len(features))
        return loss

    def validation_step(self, batch: tuple[torch.Tensor, torch.Tensor, torch.Tensor], batch_idx: int) -> None:
        """The loss and, with an evaluator, IoU, localization and centre error of a validation batch."""
        features, label, index = batch
        output = self(features)
        n = len(features)
        self.log("val_loss", self.loss(output, label), on_epoch=True, prog_bar=True, batch_size=n, sync_dist=True)
        if self.evaluator is None or self.rule is None:
            return
        images = output.detach().float().cpu().numpy()
        indices = index.cpu().tolist()
        for k, fraction in enumerate(THRESHOLD_FRACTIONS):
            masks = self.rule.at_fraction(self.target, fraction).mask(images, self.target)
            scores = self.evaluator.score_batch(masks, indices)
            centres = [m["centre_error_cm"] for m in scores if m["centre_error_cm"] is not None]
            sums = {
                "n": len(scores),
                "iou": sum(m["iou"] for m in scores),
                "localized": sum(float(m["localized"]) for m in scores),
                "centre_n": len(centres),
                "centre_cm": sum(centres),
            }
            for key, value in sums.items():
                self._sum(key, k).update(torch.tensor(float(value), dtype=torch.float64))

    def on_validation_epoch_end(self) -> None:
        """Logs the metrics of the best mask threshold of this validation (by IoU) and remembers its fraction."""
        if self.evaluator is None or self.rule is None:
            return
        fractions = range(len(THRESHOLD_FRACTIONS))
        totals = {key: [float(self._sum(key, k).compute()) for k in fractions] for key in _SWEEP_SUMS}
        for key in _SWEEP_SUMS:
            for k in fractions:
                self._sum(key, k).reset()
        if not totals["n"][0]:
            return
        ious = [s / totals["n"][0] for s in totals["iou"]]
        best = int(np.argmax(ious))  # the first of equal IoUs: the lowest fraction
        self.threshold_fraction = THRESHOLD_FRACTIONS[best]
        self.log("val_iou", ious[best], prog_bar=True)
        self.log("val_iou_midpoint", ious[THRESHOLD_FRACTIONS.index(0.5)])
        self.log("val_threshold_fraction", self.threshold_fraction)
        self.log("val_localization", totals["localized"][best] / totals["n"][0], prog_bar=True)
        if totals["centre_n"][best]:
            self.log("val_centre_cm", totals["centre_cm"][best] / totals["centre_n"][best])

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Saves the best mask threshold fraction of the latest validation with the weights."""
        checkpoint["mask_threshold_fraction"] = self.threshold_fraction

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Restores the mask threshold fraction saved with the weights (none in older checkpoints)."""
        self.threshold_fraction = checkpoint.get("mask_threshold_fraction")

    def configure_optimizers(self) -> Any:
        """Adam with the learning rate multiplied by ``gamma`` at each milestone epoch."""
        optimizer = torch.optim.Adam(self.parameters(), lr=self.hparams["lr"])
        schedule = torch.optim.lr_scheduler.MultiStepLR(
            optimizer, milestones=list(self.hparams["milestones"]), gamma=self.hparams["gamma"]
        )
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": schedule, "interval": "epoch"}}

    def on_train_epoch_start(self) -> None:
        """Tells the training set the epoch (its augmentation draws depend on it)."""
        datamodule = getattr(self.trainer, "datamodule", None)
        if datamodule is not None:
            datamodule.set_epoch(self.current_epoch)


class BoomboxDataModule(L.LightningDataModule):
    """Training and validation loaders of a data set's split (the training set optionally augmented)."""

    def __init__(
        self,
        data: Any,
        split: dict[str, np.ndarray],
        *,
        target: str,
        batch_size: int = 32,
        workers: int = 0,
        augment: Augment | None = None,
        seed: int = 0,
    ) -> None:
        super().__init__()
        self.batch_size, self.workers = batch_size, workers
        self.train_set = TorchDataset(data, split["train"], target=target, augment=augment, seed=seed)
        self.val_set = TorchDataset(data, split["val"], target=target)

    def set_epoch(self, epoch: int) -> None:
        """The epoch of the training set's augmentation."""
        self.train_set.set_epoch(epoch)

    def _loader(self, dataset: Any, *, shuffle: bool, drop_last: bool = False) -> torch.utils.data.DataLoader:
        return torch.utils.data.DataLoader(
            dataset,
            batch_size=self.batch_size,
            shuffle=shuffle,
            drop_last=drop_last,
            num_workers=self.workers,
            persistent_workers=False,
            pin_memory=torch.cuda.is_available(),
        )

    def train_dataloader(self) -> torch.utils.data.DataLoader:
        """The shuffled training loader (its augmentation set to the trainer's epoch, also on resume)."""
        world = 1
        if self.trainer is not None:
            self.set_epoch(self.trainer.current_epoch)
            world = self.trainer.world_size
        # BatchNorm of the 1 x 1 bottleneck cannot train on a batch of one sample: drop such a last batch.
        per_process = -(-len(self.train_set) // world)
        return self._loader(self.train_set, shuffle=True, drop_last=per_process % self.batch_size == 1)

    def val_dataloader(self) -> torch.utils.data.DataLoader:
        """The validation loader, in index order."""
        return self._loader(self.val_set, shuffle=False)
