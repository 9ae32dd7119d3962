"""Training with PyTorch Lightning 2: the options, the split and the Trainer setup of both networks — the
pose network (``target="pose"``, ``boombox.pose_training``: what ships) and the paper's image networks
(``target="rgb"`` or ``"depth"``, ``boombox.paper_training``). Runs are seeded and deterministic; what a
run writes into its directory (the split, the run record, the checkpoints, the logs) is ``boombox.runs``.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger

from boombox.augment import Augment
from boombox.data import BoomboxData, split_indices
from boombox.model.pose import PoseTargets, mirrors
from boombox.paper_training import MILESTONES, BoomboxDataModule, BoomboxModule
from boombox.pose_training import PoseDataModule, PoseModule
from boombox.runs import (
    CSV_LOGS,
    RUN_FORMAT_VERSION,
    TENSORBOARD_LOGS,
    best_checkpoint,
    check_data,
    checkpoint_dir,
    last_checkpoint,
    load_module,
    manifest_reference,
    read_run,
    relative_path,
    write_run,
    write_split,
)
from boombox.scoring import DEPTH_SCALE, Evaluator, MaskRule, calibrate_thresholds
from boombox.timing import timing_table, timing_width

log = logging.getLogger(__name__)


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
    ``width``, ``hidden``, ``dropout``, ``weight_decay``, ``mirror``, ``binarise`` (the features cut to
    0 / 1 at that level), ``timing`` (the timing branch: the mic pairs' GCC-PHAT delays as a second
    input, ``boombox.timing``; needs ``mirror`` 0) and ``init`` (a pose run whose best weights it starts
    from: fine-tuning) are its own), "rgb" or "depth" one of the paper's networks (``milestones``,
    ``gamma``, ``foreground_weight``, ``augment`` are theirs). ``shapes`` keeps the training and
    validation drops of those shapes only (the test split keeps all, so that its per-shape scores show
    the transfer to the others); ``epochs``, ``batch_size`` and ``lr`` default to the recipe of each
    (``RECIPES``)."""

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
    binarise: float | None = None
    timing: bool = False
    shapes: Sequence[str] | None = None
    init: Path | None = None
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
        self.init = Path(self.init) if self.init is not None else None
        self.shapes = list(self.shapes) if self.shapes is not None else None
        if self.target not in TARGETS:
            raise TrainError(f"target must be one of {', '.join(TARGETS)}, got {self.target!r}")
        recipe = self.recipe()
        self.epochs, self.batch_size, self.lr = recipe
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
        if not (recipe.lr > 0 and 0 < self.gamma <= 1):
            raise TrainError(f"lr must be > 0 and gamma in (0, 1], got lr {recipe.lr}, gamma {self.gamma}")
        if not (0.0 <= self.dropout < 1.0 and 0.0 <= self.mirror <= 1.0 and self.weight_decay >= 0):
            raise TrainError(
                f"dropout must lie in [0, 1), mirror in [0, 1] and weight_decay >= 0, got dropout {self.dropout}, "
                f"mirror {self.mirror}, weight_decay {self.weight_decay}"
            )
        if self.binarise is not None and not 0.0 <= self.binarise < 1.0:
            raise TrainError(f"binarise must be a feature level in [0, 1), got {self.binarise}")
        if self.shapes is not None and not self.shapes:
            raise TrainError("shapes: expected at least one shape name, got none")
        if self.arch == "paper" and (self.binarise is not None or self.init is not None or self.timing):
            raise TrainError("binarise, timing and init are options of the pose network, not the paper's networks")
        if self.timing and self.mirror > 0:
            raise TrainError(f"timing inputs are not mirrored: --timing needs --mirror 0, got {self.mirror}")
        if self.arch == "pose" and (self.augment is not None or self.foreground_weight != 1.0):
            raise TrainError(
                "--augment and --foreground-weight are options of the paper's networks, not the pose network"
            )

    @property
    def arch(self) -> str:
        """ "pose" for the pose network, "paper" for the paper's image networks."""
        return "pose" if self.target == "pose" else "paper"

    def recipe(self) -> Recipe:
        """The epochs, batch size and learning rate: as given, else the recipe's of ``arch`` (``RECIPES``;
        construction fills them in, so that the options record what the run trains with)."""
        defaults = RECIPES[self.arch]
        return Recipe(
            epochs=int(defaults["epochs"]) if self.epochs is None else self.epochs,
            batch_size=int(defaults["batch_size"]) if self.batch_size is None else self.batch_size,
            lr=float(defaults["lr"]) if self.lr is None else self.lr,
        )


class Recipe(NamedTuple):
    """The options whose defaults differ between the pose network and the paper's networks."""

    epochs: int
    batch_size: int
    lr: float


def make_split(data: Any, options: TrainOptions) -> dict[str, np.ndarray]:
    """The split of ``options`` (drawn by ``split_seed``, ``seed`` where it is None; with the training set
    cut to ``max_train_samples`` by the same seed)."""
    seed = options.seed if options.split_seed is None else options.split_seed
    split = split_indices(data, how=options.split, seed=seed, val=options.val, test=options.test)
    split = {k: np.asarray(v, dtype=np.int64) for k, v in split.items()}
    if options.shapes is not None:
        known = {str(s["shape"]) for s in data.samples}
        unknown = sorted(set(options.shapes) - known)
        if unknown:
            raise TrainError(f"shapes {unknown}: the data set holds {sorted(known)}")
        keep = set(options.shapes)
        for part in ("train", "val"):
            split[part] = np.array([i for i in split[part] if str(data.samples[int(i)]["shape"]) in keep], np.int64)
    for part in ("train", "val"):
        if len(split[part]) == 0:
            raise TrainError(f"the {options.split} split leaves no {part} samples (data set of {len(data)} samples)")
    if options.max_train_samples is not None and options.max_train_samples < len(split["train"]):
        rng = np.random.default_rng(seed)
        split["train"] = np.sort(rng.choice(split["train"], options.max_train_samples, replace=False))
    return split


#: Options a resumed run must keep (they shape its network or its loss).
_RESUMED_OPTIONS = {
    "pose": ("frames", "width", "hidden", "dropout", "mirror", "weight_decay", "binarise", "timing"),
    "paper": ("foreground_weight",),
}


def _paper_module(
    data: Any, split: dict[str, np.ndarray], options: TrainOptions, evaluator: Evaluator, rule: MaskRule | None
) -> tuple[L.LightningModule, L.LightningDataModule]:
    """The paper's network for ``options.target`` and its data."""
    module = BoomboxModule(
        target=options.target,
        in_channels=int(data.features.shape[1]),
        lr=options.recipe().lr,
        milestones=options.milestones,
        gamma=options.gamma,
        foreground_weight=options.foreground_weight,
        evaluator=evaluator,
        rule=rule,
        masks=data,
    )
    datamodule = BoomboxDataModule(
        data,
        split,
        target=options.target,
        batch_size=options.recipe().batch_size,
        workers=options.workers,
        augment=options.augment,
        seed=options.seed,
    )
    return module, datamodule


def _pose_module(
    data: Any, split: dict[str, np.ndarray], options: TrainOptions, evaluator: Evaluator
) -> tuple[L.LightningModule, L.LightningDataModule]:
    """The pose network of ``options`` and its data (the box's mirrors where ``options.mirror`` > 0)."""
    c, m, f = (int(v) for v in data.features.shape[1:])
    if options.frames > f:
        raise TrainError(f"frames {options.frames}: the data set's features have {f} frames")
    box = data.box
    table = None
    if options.timing:
        table = timing_table(data, np.concatenate([split["train"], split["val"]]), progress=options.progress)
    module = PoseModule(
        in_channels=c,
        n_mels=m,
        frames=options.frames,
        width=options.width,
        hidden=options.hidden,
        dropout=options.dropout,
        lr=options.recipe().lr,
        weight_decay=options.weight_decay,
        mirror=options.mirror,
        binarise=options.binarise,
        timing=timing_width(c) if options.timing else 0,
        targets=PoseTargets.of(data.samples, box),
        timing_table=table,
        evaluator=evaluator,
        box=box,
        views=mirrors(box) if options.mirror > 0 else mirrors(box)[:1],
    )
    if options.init is not None:
        start = load_module(best_checkpoint(options.init))
        if not isinstance(start, PoseModule):
            raise TrainError(f"init {options.init}: a run of the paper's networks, not of the pose network")
        theirs = {k: tuple(v.shape) for k, v in start.net.state_dict().items()}
        ours = {k: tuple(v.shape) for k, v in module.net.state_dict().items()}
        if theirs != ours or start.net.binarise != module.net.binarise or start.net.timing != module.net.timing:
            raise TrainError(
                f"init {options.init}: its network differs from this run's (frames, width, hidden, binarise, timing, "
                "channels and mel bands must match)"
            )
        module.net.load_state_dict(start.net.state_dict())
    datamodule = PoseDataModule(
        data, split, frames=options.frames, batch_size=options.recipe().batch_size, workers=options.workers
    )
    return module, datamodule


def train(options: TrainOptions) -> dict[str, Any]:
    """Trains one network as ``options`` say; the summary (best val IoU, its epoch, checkpoint paths)."""
    torch.set_num_threads(options.threads or (1 if not torch.cuda.is_available() else torch.get_num_threads()))
    L.seed_everything(options.seed, workers=True)
    data = BoomboxData(options.data)
    out = options.out
    ckpt_dir, last = checkpoint_dir(out), last_checkpoint(out)
    if options.resume and not last.exists():
        raise TrainError(f"--resume needs {last}, which does not exist")
    if not options.resume and last.exists():
        raise TrainError(f"{out} already holds a run ({relative_path(last, out)}); pass --resume or another --out")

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
        write_split(
            out,
            split,
            how=options.split,
            seed=options.seed if options.split_seed is None else options.split_seed,
            val=options.val,
            test=options.test,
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
        write_run(out, run)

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
        max_epochs=options.recipe().epochs,
        accelerator=options.accelerator,
        devices=options.devices,
        num_nodes=options.num_nodes,
        strategy=options.strategy,
        deterministic=True,
        logger=[CSVLogger(out, name=CSV_LOGS), TensorBoardLogger(out, name=TENSORBOARD_LOGS)],
        callbacks=[best_cb, last_cb],
        enable_progress_bar=options.progress,
        log_every_n_steps=max(1, min(50, len(split["train"]) // options.recipe().batch_size)),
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
        "best_checkpoint": relative_path(best_path, out) if best_path else None,
        "mask_threshold_fraction": fraction,
        "last_checkpoint": relative_path(last, out),
        "epochs": int(trainer.current_epoch),
        "train_samples": int(len(split["train"])),
        "val_samples": int(len(split["val"])),
        "metrics": {k: float(v) for k, v in trainer.callback_metrics.items() if v.numel() == 1},
    }
    if trainer.is_global_zero:
        run["result"] = result
        write_run(out, run)
    return result
