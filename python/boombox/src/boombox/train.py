"""Training with PyTorch Lightning 2: the run directory, the split and the Trainer setup of both networks
— the pose network (``target="pose"``, ``boombox.pose_training``: what ships) and the paper's image networks
(``target="rgb"`` or ``"depth"``: the LightningModule and DataModule here).

The paper's recipe: one network per output (RGB with MSE on rgb / 255, depth with L1 on mm / 430 over
the pixels the camera has a reading for), Adam at 1e-3 halved at epochs 20, 50 and 100, batch 32,
model selection on validation IoU (at the best of the mask thresholds ``THRESHOLD_FRACTIONS``, see
``boombox.evaluate``; the run's mask rule keeps the best checkpoint's). ``foreground_weight`` (1, the
recipe, by default) weighs the training loss of the block's pixels (the label masks) that many times the
floor's, so the few pixels that carry the block's position are not drowned by the floor's; validation
losses stay unweighted. Runs are seeded and
deterministic; a run directory holds the split
(``split.json``), the run record (``run.json``: the data set's manifest reference, the mask rule, the
box, the options), the checkpoints (``checkpoints/best-*.ckpt`` by validation IoU and
``checkpoints/last.ckpt`` to resume from) and the CSV and TensorBoard logs.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
import torchmetrics
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger
from lightning.pytorch.utilities import rank_zero_only

from boombox.augment import Augment
from boombox.data import BoomboxData, TorchDataset, split_indices
from boombox.evaluate import (
    DEPTH_SCALE,
    THRESHOLD_FRACTIONS,
    Evaluator,
    MaskRule,
    calibrate_thresholds,
)
from boombox.model import EncoderDecoder
from boombox.model.pose import PoseTargets, mirrors

log = logging.getLogger(__name__)

RUN_FORMAT_VERSION = 1
#: The per-fraction sums a validation accumulates (see ``BoomboxModule``).
_SWEEP_SUMS = ("n", "iou", "localized", "centre_n", "centre_cm")
#: Milestones (epochs) at which the learning rate is halved: the authors' schedule.
MILESTONES: tuple[int, ...] = (20, 50, 100)


class TrainError(ValueError):
    """Training options or a run directory that do not fit."""


#: The targets: the pose network's, and the paper's two image networks'.
TARGETS = ("pose", "rgb", "depth")
#: Defaults that differ between the pose network and the paper's networks: epochs, batch size, learning rate.
RECIPES: dict[str, dict[str, Any]] = {
    "pose": {"epochs": 40, "batch_size": 64, "lr": 2e-3},
    "paper": {"epochs": 150, "batch_size": 32, "lr": 1e-3},
}


@dataclasses.dataclass
class TrainOptions:
    """Everything ``boombox train`` takes. ``target`` "pose" trains the pose network (``frames``,
    ``width``, ``hidden``, ``dropout``, ``weight_decay`` and ``mirror`` are its own), "rgb" or "depth" one
    of the paper's networks (``milestones``, ``gamma``, ``foreground_weight``, ``augment`` are theirs);
    ``epochs``, ``batch_size`` and ``lr`` default to the recipe of each (``RECIPES``)."""

    data: Path
    target: str
    out: Path
    epochs: int | None = None
    batch_size: int | None = None
    lr: float | None = None
    frames: int = 32
    width: int = 24
    hidden: int = 256
    dropout: float = 0.2
    weight_decay: float = 1e-4
    mirror: float = 0.5
    milestones: tuple[int, ...] = MILESTONES
    gamma: float = 0.5
    seed: int = 0
    split_seed: int | None = None
    split: str = "random"
    val: Sequence[str | int] | None = None
    test: Sequence[str | int] | None = None
    augment: Augment | None = None
    workers: int = 0
    threads: int | None = None
    max_train_samples: int | None = None
    resume: bool = False
    foreground_weight: float = 1.0
    accelerator: str = "auto"
    devices: int | str = "auto"
    num_nodes: int = 1
    strategy: str = "auto"
    progress: bool = True

    def __post_init__(self) -> None:
        self.data, self.out = Path(self.data), Path(self.out)
        if self.target not in TARGETS:
            raise TrainError(f"target must be one of {', '.join(TARGETS)}, got {self.target!r}")
        for name, value in RECIPES[self.arch].items():
            if getattr(self, name) is None:
                setattr(self, name, value)
        for name in ("epochs", "batch_size", "num_nodes", "frames", "width", "hidden"):
            if getattr(self, name) < 1:
                raise TrainError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.workers < 0:
            raise TrainError(f"workers must be at least 0, got {self.workers}")
        if self.threads is not None and self.threads < 1:
            raise TrainError(f"threads must be at least 1, got {self.threads}")
        if self.max_train_samples is not None and self.max_train_samples < 1:
            raise TrainError(f"max_train_samples must be at least 1, got {self.max_train_samples}")
        if self.split not in ("random", "session", "box"):
            raise TrainError(f"split must be 'random', 'session' or 'box', got {self.split!r}")
        if not self.foreground_weight >= 1:
            raise TrainError(f"foreground_weight must be at least 1, got {self.foreground_weight}")
        if not (self.lr > 0 and 0 < self.gamma <= 1):
            raise TrainError(f"lr must be > 0 and gamma in (0, 1], got lr {self.lr}, gamma {self.gamma}")
        if not (0.0 <= self.dropout < 1.0 and 0.0 <= self.mirror <= 1.0 and self.weight_decay >= 0):
            raise TrainError(
                f"dropout must lie in [0, 1), mirror in [0, 1] and weight_decay >= 0, got dropout {self.dropout}, "
                f"mirror {self.mirror}, weight_decay {self.weight_decay}"
            )
        if self.arch == "pose" and (self.augment is not None or self.foreground_weight != 1.0):
            raise TrainError(
                "--augment and --foreground-weight are options of the paper's networks, not the pose network"
            )

    @property
    def arch(self) -> str:
        """ "pose" for the pose network, "paper" for the paper's image networks."""
        return "pose" if self.target == "pose" else "paper"


class BoomboxModule(L.LightningModule):
    """One network (RGB or depth) with its loss, optimizer, schedule and validation metrics.

    ``evaluator`` and ``rule`` (set by ``train``, not saved) turn validation outputs into masks and
    ``boombox_rs.evaluate`` metrics; without them only the loss is logged. ``rule`` holds the labels'
    midpoint thresholds; each validation scores the masks at every fraction of ``THRESHOLD_FRACTIONS``
    (``MaskRule.at_fraction``) and logs the best fraction's metrics as ``val_iou``, ``val_localization``
    and ``val_centre_cm``, the fraction as ``val_threshold_fraction`` and the midpoint's IoU as
    ``val_iou_midpoint``; ``threshold_fraction`` (saved in the checkpoints) is the latest best fraction.
    With ``foreground_weight`` above 1, ``masks`` (set by ``train``: the data set, whose ``mask`` holds the
    label masks by sample index) gives each training pixel its weight.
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
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.target = target
        self.net = EncoderDecoder(in_channels=in_channels, target=target)  # type: ignore[arg-type]
        self.evaluator: Evaluator | None = None
        self.rule: MaskRule | None = None
        self.masks: BoomboxData | None = None
        self.threshold_fraction: float | None = None
        # Per fraction: sums of IoU, localization and centre error, and the counts (synchronised under DDP).
        n = len(THRESHOLD_FRACTIONS)
        self.sweep = torch.nn.ModuleDict(
            {k: torch.nn.ModuleList(torchmetrics.SumMetric() for _ in range(n)) for k in _SWEEP_SUMS}
        )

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
        weight = float(self.hparams.foreground_weight)
        if weight == 1.0:
            return None
        if self.masks is None:
            raise TrainError("a foreground weight needs the label masks (BoomboxModule.masks), which are not set")
        masks = np.stack([self.masks.mask[i] for i in index.cpu().tolist()])
        if masks.shape[1:] != tuple(like.shape[2:]):
            raise TrainError(f"label masks are {masks.shape[1:]}, the network's output {tuple(like.shape[2:])}")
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
                self.sweep[key][k].update(torch.tensor(float(value), dtype=torch.float64))

    def on_validation_epoch_end(self) -> None:
        """Logs the metrics of the best mask threshold of this validation (by IoU) and remembers its fraction."""
        if self.evaluator is None or self.rule is None:
            return
        totals = {key: [float(m.compute()) for m in metrics] for key, metrics in self.sweep.items()}
        for metrics in self.sweep.values():
            for m in metrics:
                m.reset()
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
        optimizer = torch.optim.Adam(self.parameters(), lr=self.hparams.lr)
        schedule = torch.optim.lr_scheduler.MultiStepLR(
            optimizer, milestones=list(self.hparams.milestones), gamma=self.hparams.gamma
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


def _plain(split: dict[str, np.ndarray]) -> dict[str, list[int]]:
    return {k: [int(i) for i in v] for k, v in split.items()}


def manifest_reference(data: Any) -> dict[str, Any]:
    """What a run records of its data set: its path, key and fingerprints."""
    m = data.manifest
    return {
        "root": str(Path(data.root).resolve()) if hasattr(data, "root") else None,
        "key": m.get("key"),
        "data_fingerprint": m["data_fingerprint"],
        "feature_fingerprint": m["feature_fingerprint"],
        "format_version": m.get("format_version"),
    }


def make_split(data: Any, options: TrainOptions) -> dict[str, np.ndarray]:
    """The split of ``options`` (drawn by ``split_seed``, ``seed`` where it is None; with the training set
    cut to ``max_train_samples`` by the same seed)."""
    seed = options.seed if options.split_seed is None else options.split_seed
    split = split_indices(data, how=options.split, seed=seed, val=options.val, test=options.test)
    split = {k: np.asarray(v, dtype=np.int64) for k, v in split.items()}
    for part in ("train", "val"):
        if len(split[part]) == 0:
            raise TrainError(f"the {options.split} split leaves no {part} samples (data set of {len(data)} samples)")
    if options.max_train_samples is not None and options.max_train_samples < len(split["train"]):
        rng = np.random.default_rng(seed)
        split["train"] = np.sort(rng.choice(split["train"], options.max_train_samples, replace=False))
    return split


def _relative(path: Path, out: Path) -> str:
    """``path`` relative to the run directory ``out`` (Lightning keeps checkpoint paths absolute)."""
    try:
        return str(path.resolve().relative_to(out.resolve()))
    except ValueError:
        return str(path)


@rank_zero_only
def _write_json(path: Path, value: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(value, indent=2))
    tmp.replace(path)


def read_run(run_dir: str | Path) -> dict[str, Any]:
    """A run directory's record (run.json) with its split (split.json) under "split"."""
    run_dir = Path(run_dir)
    try:
        run = json.loads((run_dir / "run.json").read_text())
        split = json.loads((run_dir / "split.json").read_text())
    except FileNotFoundError as err:
        raise TrainError(f"{run_dir} is not a training run directory: missing {Path(err.filename).name}") from err
    if run.get("format_version") != RUN_FORMAT_VERSION:
        raise TrainError(
            f"{run_dir}/run.json: format_version {RUN_FORMAT_VERSION} expected, got {run.get('format_version')}"
        )
    run["split"] = {k: np.asarray(v, dtype=np.int64) for k, v in split["indices"].items()}
    return run


def best_checkpoint(run_dir: str | Path) -> Path:
    """The checkpoint of the best validation IoU of a run (from run.json), else ``last.ckpt``."""
    run_dir = Path(run_dir)
    run = json.loads((run_dir / "run.json").read_text()) if (run_dir / "run.json").exists() else {}
    best = run.get("result", {}).get("best_checkpoint")
    for candidate in (best and run_dir / best, run_dir / "checkpoints" / "last.ckpt"):
        if candidate and Path(candidate).exists():
            return Path(candidate)
    raise TrainError(f"{run_dir} holds no checkpoint (expected checkpoints/best-*.ckpt or checkpoints/last.ckpt)")


def check_data(run: dict[str, Any], data: Any) -> None:
    """Refuses a data set other than the one a run was trained on (by data fingerprint)."""
    expected = run["data"]["data_fingerprint"]
    actual = data.manifest["data_fingerprint"]
    if expected != actual:
        raise TrainError(f"the run was trained on data set {expected[:16]}..., this data set is {actual[:16]}...")


#: Options a resumed run must keep (they shape its network or its loss).
_RESUMED_OPTIONS = {
    "pose": ("frames", "width", "hidden", "dropout", "mirror", "weight_decay"),
    "paper": ("foreground_weight",),
}


def _paper_module(
    data: Any, split: dict[str, np.ndarray], options: TrainOptions, evaluator: Evaluator, rule: MaskRule | None
) -> tuple[L.LightningModule, L.LightningDataModule]:
    """The paper's network for ``options.target`` and its data."""
    module = BoomboxModule(
        target=options.target,
        in_channels=int(data.features.shape[1]),
        lr=options.lr,
        milestones=options.milestones,
        gamma=options.gamma,
        foreground_weight=options.foreground_weight,
    )
    module.masks = data
    module.evaluator = evaluator
    module.rule = rule
    datamodule = BoomboxDataModule(
        data,
        split,
        target=options.target,
        batch_size=options.batch_size,
        workers=options.workers,
        augment=options.augment,
        seed=options.seed,
    )
    return module, datamodule


def _pose_module(
    data: Any, split: dict[str, np.ndarray], options: TrainOptions, evaluator: Evaluator
) -> tuple[L.LightningModule, L.LightningDataModule]:
    """The pose network of ``options`` and its data (the box's mirrors where ``options.mirror`` > 0)."""
    from boombox.pose_training import PoseDataModule, PoseModule

    c, m, f = (int(v) for v in data.features.shape[1:])
    if options.frames > f:
        raise TrainError(f"frames {options.frames}: the data set's features have {f} frames")
    box = data.box
    module = PoseModule(
        in_channels=c,
        n_mels=m,
        frames=options.frames,
        width=options.width,
        hidden=options.hidden,
        dropout=options.dropout,
        lr=options.lr,
        weight_decay=options.weight_decay,
        mirror=options.mirror,
    )
    module.targets = PoseTargets.of(data.samples, box)
    module.evaluator = evaluator
    module.box = box
    module.views = mirrors(box) if options.mirror > 0 else mirrors(box)[:1]
    datamodule = PoseDataModule(
        data, split, frames=options.frames, batch_size=options.batch_size, workers=options.workers
    )
    return module, datamodule


def train(options: TrainOptions) -> dict[str, Any]:
    """Trains one network as ``options`` say; the summary (best val IoU, its epoch, checkpoint paths)."""
    torch.set_num_threads(options.threads or (1 if not torch.cuda.is_available() else torch.get_num_threads()))
    L.seed_everything(options.seed, workers=True)
    data = BoomboxData(options.data)
    out = options.out
    ckpt_dir = out / "checkpoints"
    last = ckpt_dir / "last.ckpt"
    if options.resume and not last.exists():
        raise TrainError(f"--resume needs {last}, which does not exist")
    if not options.resume and last.exists():
        raise TrainError(f"{out} already holds a run (checkpoints/last.ckpt); pass --resume or another --out")

    if options.resume:
        run = read_run(out)
        check_data(run, data)
        if run["target"] != options.target:
            raise TrainError(f"the run in {out} trains target {run['target']!r}, not {options.target!r}")
        for name in _RESUMED_OPTIONS[options.arch]:
            recorded, given = run["options"].get(name, getattr(options, name)), getattr(options, name)
            if recorded != given:
                raise TrainError(f"the run in {out} trains with {name} {recorded}, not {given}")
        split = run["split"]
        rule = MaskRule(**run["label_mask_rule"]) if "label_mask_rule" in run else None
    else:
        split = make_split(data, options)
        rule = None
        if options.arch == "paper":
            rule = MaskRule.from_manifest(data.manifest, **calibrate_thresholds(data, split["train"]))
        _write_json(
            out / "split.json",
            {
                "how": options.split,
                "seed": options.seed if options.split_seed is None else options.split_seed,
                "val": options.val,
                "test": options.test,
                "indices": _plain(split),
            },
        )
        run = {
            "format_version": RUN_FORMAT_VERSION,
            "target": options.target,
            "arch": options.arch,
            "data": manifest_reference(data),
            "box": data.box.to_dict(),
            "options": {
                k: (str(v) if isinstance(v, Path) else v.to_dict() if isinstance(v, Augment) else v)
                for k, v in dataclasses.asdict(options).items()
                if k != "augment"
            }
            | {"augment": options.augment.to_dict() if options.augment else None},
            "train_samples": int(len(split["train"])),
        }
        if rule is not None:
            run |= {"mask_rule": rule.to_dict(), "label_mask_rule": rule.to_dict(), "depth_scale": DEPTH_SCALE}
        _write_json(out / "run.json", run)

    evaluator = Evaluator(data)
    if options.arch == "pose":
        module, datamodule = _pose_module(data, split, options, evaluator)
    else:
        module, datamodule = _paper_module(data, split, options, evaluator, rule)
    best_cb = ModelCheckpoint(
        dirpath=ckpt_dir,
        filename="best-{epoch:03d}-{val_iou:.4f}",
        monitor="val_iou",
        mode="max",
        save_top_k=1,
        auto_insert_metric_name=False,
    )
    # Lightning's save_last writes last.ckpt only when a best checkpoint is written: a second callback
    # without a monitor writes it after every epoch, so --resume goes on from the last epoch.
    last_cb = ModelCheckpoint(dirpath=ckpt_dir, filename=last.stem, save_top_k=1, enable_version_counter=False)
    trainer = L.Trainer(
        default_root_dir=out,
        max_epochs=options.epochs,
        accelerator=options.accelerator,
        devices=options.devices,
        num_nodes=options.num_nodes,
        strategy=options.strategy,
        deterministic=True,
        logger=[CSVLogger(out, name="csv"), TensorBoardLogger(out, name="tensorboard")],
        callbacks=[best_cb, last_cb],
        enable_progress_bar=options.progress,
        log_every_n_steps=max(1, min(50, len(split["train"]) // options.batch_size)),
        num_sanity_val_steps=0,
    )
    trainer.fit(module, datamodule=datamodule, ckpt_path=str(last) if options.resume else None)

    best_path = Path(best_cb.best_model_path) if best_cb.best_model_path else None
    best_epoch, fraction = None, None
    if best_path is not None and best_path.exists():
        best = torch.load(best_path, map_location="cpu", weights_only=False)
        best_epoch, fraction = int(best["epoch"]), best.get("mask_threshold_fraction")
    if rule is not None:
        # The network's mask rule: the labels' rule at the threshold that was best for the best checkpoint.
        run["mask_rule"] = (rule.at_fraction(options.target, fraction) if fraction is not None else rule).to_dict()
    result = {
        "best_val_iou": float(best_cb.best_model_score) if best_cb.best_model_score is not None else None,
        "best_epoch": best_epoch,
        "best_checkpoint": _relative(best_path, out) if best_path else None,
        "mask_threshold_fraction": fraction,
        "last_checkpoint": _relative(last, out),
        "epochs": int(trainer.current_epoch),
        "train_samples": int(len(split["train"])),
        "val_samples": int(len(split["val"])),
        "metrics": {k: float(v) for k, v in trainer.callback_metrics.items() if v.numel() == 1},
    }
    if trainer.is_global_zero:
        run["result"] = result
        run.pop("split", None)
        _write_json(out / "run.json", run)
    return result


def load_module(checkpoint: str | Path) -> L.LightningModule:
    """The network of a checkpoint (a pose or a paper's network), on the CPU in eval mode."""
    from boombox.pose_training import PoseModule

    meta = torch.load(str(checkpoint), map_location="cpu", weights_only=False)
    kind = PoseModule if "position_scale" in meta.get("hyper_parameters", {}) else BoomboxModule
    return kind.load_from_checkpoint(str(checkpoint), map_location="cpu").eval()
