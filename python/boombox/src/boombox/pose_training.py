"""Training the pose network with PyTorch Lightning 2: its LightningModule and DataModule.

The recipe: AdamW (learning rate 2e-3, weight decay 1e-4) on a one-cycle schedule over the run's
epochs, batch 64, the loss of ``boombox.model.pose.pose_loss``; each training sample is shown as the
box's mirror image in x and in y, each with probability ``mirror`` (0.5), where the box's mic layout is
symmetric (``boombox.model.pose.mirrors``). Validation decodes and draws each pose with the service's
Rust code (``boombox_rs.render_pose``) and scores the drawn mask as any network's mask is scored
(``boombox.scoring.Evaluator``): ``val_iou`` (what selects the checkpoint), ``val_localization``,
``val_centre_cm`` (mean) and ``val_centre_cm_median``, ``val_shape_accuracy``, beside ``val_loss``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import lightning as L
import numpy as np
import torch
import torchmetrics

import boombox_rs
from boombox.model.pose import Mirror, PoseNet, PoseTargets, mirror_batch, pose_loss
from boombox.scoring import Evaluator

#: Samples read from the memory-mapped features at a time when a split is loaded into memory.
_CHUNK = 512
#: The sums a validation accumulates (synchronised under DDP).
_SUMS = ("n", "iou", "localized", "centre_n", "centre_cm", "shape_ok")


class PoseModule(L.LightningModule):
    """The pose network with its loss, optimizer, schedule, mirrored training and validation metrics.

    ``targets`` (``PoseTargets`` of the whole data set, by sample index: what training and validation
    need), ``evaluator`` and ``box`` (validation's drawn poses and their metrics, logged where both are given)
    and ``views`` (the box's mirrors training samples are shown as; the first, the box itself, is skipped)
    are given by ``boombox.train.train`` and not saved; the network's hyperparameters are. A module loaded
    from a checkpoint has none of them: it predicts. A network with the timing branch (``timing`` > 0)
    looks its batches' timing inputs up in ``timing_table`` [samples, timing] (``boombox.timing``), by
    sample index, as it does its targets.
    """

    def __init__(
        self,
        *,
        in_channels: int = 4,
        n_mels: int = 128,
        frames: int = 32,
        width: int = 24,
        hidden: int = 256,
        dropout: float = 0.2,
        position_scale: float = 0.05,
        lr: float = 2e-3,
        weight_decay: float = 1e-4,
        mirror: float = 0.5,
        binarise: float | None = None,
        timing: int = 0,
        targets: PoseTargets | None = None,
        timing_table: np.ndarray | None = None,
        evaluator: Evaluator | None = None,
        box: boombox_rs.BoxDescription | None = None,
        views: Sequence[Mirror] = (),
    ) -> None:
        super().__init__()
        self.save_hyperparameters(ignore=["targets", "evaluator", "box", "views", "timing_table"])
        self.target = "pose"
        self.net = PoseNet(
            in_channels=in_channels,
            n_mels=n_mels,
            frames=frames,
            width=width,
            hidden=hidden,
            dropout=dropout,
            position_scale=position_scale,
            binarise=binarise,
            timing=timing,
        )
        if timing and mirror > 0:
            raise ValueError(
                f"timing inputs are not mirrored: a network with the timing branch needs mirror 0, got {mirror}"
            )
        self.timing_table = (
            None if timing_table is None else torch.from_numpy(np.asarray(timing_table, dtype=np.float32))
        )
        self.targets = targets
        self.evaluator = evaluator
        self.box = box
        self.views = list(views)
        self.sums = torch.nn.ModuleDict({k: torchmetrics.SumMetric() for k in _SUMS})
        self.centres = torchmetrics.CatMetric()

    def _sum(self, key: str) -> torchmetrics.SumMetric:
        """The validation sum ``key`` (``sums`` is a ModuleDict, whose items are typed as any Module)."""
        metric = self.sums[key]
        if not isinstance(metric, torchmetrics.SumMetric):
            raise TypeError(f"sums[{key!r}] is {type(metric).__name__}, not a SumMetric")
        return metric

    def forward(self, features: torch.Tensor, timing: torch.Tensor | None = None) -> torch.Tensor:
        """The raw output [B, 13] (``boombox.model.pose.RAW_ENTRIES``)."""
        return self.net(features, timing)

    def _timing(self, index: torch.Tensor) -> torch.Tensor | None:
        """The timing inputs of the batch's samples (None for a network without the timing branch)."""
        if not self.net.timing:
            return None
        if self.timing_table is None:
            raise RuntimeError(
                "PoseModule reads timing inputs but was built without timing_table= (boombox.train gives it)"
            )
        return self.timing_table[index.cpu()].to(self.device)

    def _targets(self, index: torch.Tensor) -> dict[str, torch.Tensor]:
        if self.targets is None:
            raise RuntimeError("PoseModule was built without targets: give it targets= (as boombox.train.train does)")
        return {k: v.to(self.device) for k, v in self.targets.batch(index.cpu().numpy()).items()}

    def training_step(self, batch: tuple[torch.Tensor, torch.Tensor], batch_idx: int) -> torch.Tensor:
        """One step: the batch, each sample mirrored in x and in y with probability ``mirror``."""
        features, index = batch
        targets = self._targets(index)
        p = float(self.hparams["mirror"])
        if p > 0 and len(self.views) > 1:
            flip_x = torch.rand(len(index), device=features.device) < p
            flip_y = torch.rand(len(index), device=features.device) < p
            for view in self.views[1:]:
                which = (flip_x == view.flip_x) & (flip_y == view.flip_y)
                features, targets = mirror_batch(features, targets, view, which)
        terms = pose_loss(self(features, self._timing(index)), targets, self.net.position_scale)
        n = len(index)
        self.log("train_loss", terms["loss"], on_step=True, on_epoch=True, prog_bar=True, batch_size=n)
        self.log("train_centre_loss", terms["centre"], on_epoch=True, on_step=False, batch_size=n)
        return terms["loss"]

    def validation_step(self, batch: tuple[torch.Tensor, torch.Tensor], batch_idx: int) -> None:
        """The loss and the drawn poses' metrics of a validation batch."""
        features, index = batch
        raw = self(features, self._timing(index))
        terms = pose_loss(raw, self._targets(index), self.net.position_scale)
        self.log("val_loss", terms["loss"], on_epoch=True, prog_bar=True, batch_size=len(index), sync_dist=True)
        if self.evaluator is None or self.box is None:
            return
        outputs = self.net.bundle_output(raw).detach().float().cpu().numpy()
        for output, i in zip(outputs, index.cpu().tolist(), strict=True):
            metrics = score_pose(self.evaluator, output, int(i), self.box)
            self._sum("n").update(1.0)
            self._sum("iou").update(metrics["iou"])
            self._sum("localized").update(float(metrics["localized"]))
            self._sum("shape_ok").update(float(bool(metrics["shape_correct"])))
            if metrics["centre_error_cm"] is not None:
                self._sum("centre_n").update(1.0)
                self._sum("centre_cm").update(metrics["centre_error_cm"])
                self.centres.update(metrics["centre_error_cm"])

    def on_validation_epoch_end(self) -> None:
        """Logs the epoch's validation metrics."""
        if self.evaluator is None:
            return
        totals = {k: float(self._sum(k).compute()) for k in _SUMS}
        centres = self.centres.compute() if totals["centre_n"] else torch.zeros(0)
        for k in _SUMS:
            self._sum(k).reset()
        self.centres.reset()
        if not totals["n"]:
            return
        n = totals["n"]
        self.log("val_iou", totals["iou"] / n, prog_bar=True)
        self.log("val_localization", totals["localized"] / n, prog_bar=True)
        self.log("val_shape_accuracy", totals["shape_ok"] / n)
        if totals["centre_n"]:
            self.log("val_centre_cm", totals["centre_cm"] / totals["centre_n"])
            self.log("val_centre_cm_median", float(torch.as_tensor(centres).float().median()))

    def configure_optimizers(self) -> Any:
        """AdamW on a one-cycle schedule stepped every batch over the whole run."""
        lr, weight_decay = self.hparams["lr"], self.hparams["weight_decay"]
        optimizer = torch.optim.AdamW(self.parameters(), lr=lr, weight_decay=weight_decay)
        schedule = torch.optim.lr_scheduler.OneCycleLR(
            optimizer, max_lr=lr, total_steps=int(self.trainer.estimated_stepping_batches), pct_start=0.15
        )
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": schedule, "interval": "step"}}

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """A resumed run plans its one-cycle schedule over its own epochs (``--resume`` with ``--epochs``
        raised): the restored scheduler keeps the step it reached, not the total and phases it was planned
        with (the old total would end the run at the old last step)."""
        for state in checkpoint.get("lr_schedulers", []):
            state.pop("total_steps", None)
            state.pop("_schedule_phases", None)


def score_pose(evaluator: Evaluator, output: np.ndarray, index: int, box: boombox_rs.BoxDescription) -> dict[str, Any]:
    """The metrics of one pose output (``POSE_LAYOUT`` entries) of sample ``index``: the pose decoded and
    drawn by the service's code (``boombox_rs.render_pose``) and its mask scored by ``evaluator``, with the
    decoded shape in place of the footprint's guess and the decoded confidence beside it."""
    drawn = boombox_rs.render_pose(np.ascontiguousarray(output, dtype=np.float32), box=box)
    metrics = evaluator.score(np.asarray(drawn["mask"], dtype=np.uint8), index)
    shape = evaluator.data.samples[index].get("shape")
    metrics.update(
        shape_pred=drawn["shape"],
        shape_correct=None if shape is None else drawn["shape"] == shape,
        x_pred=drawn["x"],
        y_pred=drawn["y"],
        yaw_pred=drawn["yaw"],
        up_pred=drawn["up"],
        footprint_m=[float(v) for v in drawn["footprint"]],
        sigma_cm=100.0 * drawn["sigma_m"],
        localization_probability=drawn["localization_probability"],
        shape_probability=drawn["shape_probability"],
        confidence=drawn["confidence"],
    )
    return metrics


def load_features(data: Any, indices: np.ndarray, frames: int) -> torch.Tensor:
    """The first ``frames`` frames of the features of ``indices``, in memory: [N, C, n_mels, frames]."""
    rows = [
        np.asarray(data.features[indices[a : a + _CHUNK], :, :, :frames], dtype=np.float32)
        for a in range(0, len(indices), _CHUNK)
    ]
    c, m = data.features.shape[1:3]
    return torch.from_numpy(np.concatenate(rows) if rows else np.zeros((0, c, m, frames), np.float32))


class PoseDataModule(L.LightningDataModule):
    """The training and validation samples of a split, their first ``frames`` feature frames held in
    memory; batches are (features, sample index)."""

    def __init__(
        self, data: Any, split: dict[str, np.ndarray], *, frames: int, batch_size: int = 64, workers: int = 0
    ) -> None:
        super().__init__()
        self.data, self.split, self.frames = data, split, frames
        self.batch_size, self.workers = batch_size, workers
        self.sets: dict[str, torch.utils.data.TensorDataset] = {}

    def setup(self, stage: str | None = None) -> None:
        """Loads the split's features (once)."""
        for part in ("train", "val"):
            if part not in self.sets:
                idx = np.asarray(self.split[part], dtype=np.int64)
                self.sets[part] = torch.utils.data.TensorDataset(
                    load_features(self.data, idx, self.frames), torch.from_numpy(idx)
                )

    def _loader(self, part: str, *, shuffle: bool, drop_last: bool) -> torch.utils.data.DataLoader:
        self.setup()
        return torch.utils.data.DataLoader(
            self.sets[part],
            batch_size=self.batch_size,
            shuffle=shuffle,
            drop_last=drop_last,
            num_workers=self.workers,
            pin_memory=torch.cuda.is_available(),
        )

    def train_dataloader(self) -> torch.utils.data.DataLoader:
        """Shuffled; a last batch of one sample is dropped (BatchNorm cannot train on it)."""
        world = self.trainer.world_size if self.trainer is not None else 1
        per_process = -(-len(self.split["train"]) // world)
        return self._loader("train", shuffle=True, drop_last=per_process % self.batch_size == 1)

    def val_dataloader(self) -> torch.utils.data.DataLoader:
        """In index order."""
        return self._loader("val", shuffle=False, drop_last=False)
