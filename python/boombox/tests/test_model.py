"""The networks: the paper's (exact parameter counts, shapes, layer widths, output range) and the pose
network (its output, size, the mirror symmetry of its ensemble, its loss and its targets)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from fixtures_train import shared_dataset

import boombox_rs
from boombox.data import BoomboxData
from boombox.model import POSE_LAYOUT, EncoderDecoder, PoseEnsemble, PoseNet, PoseTargets, parameter_count
from boombox.model.pose import RAW_ENTRIES, Mirror, mirror_batch, mirrors, pose_loss, unmirror, views_of

torch.set_num_threads(1)


@pytest.mark.parametrize(("target", "channels", "params"), [("rgb", 3, 2_613_898), ("depth", 1, 2_613_288)])
def test_parameter_count_and_output_shape(target: str, channels: int, params: int) -> None:
    net = EncoderDecoder(in_channels=4, target=target).eval()
    assert parameter_count(net) == params
    with torch.no_grad():
        out = net(torch.rand(2, 4, 128, 128))
    assert out.shape == (2, channels, 128, 128)
    assert 0.0 <= float(out.min()) and float(out.max()) <= 1.0


def test_layer_widths_are_the_authors() -> None:
    net = EncoderDecoder(in_channels=4, target="rgb").eval()
    convs = [m for stage in net.encoder for m in stage.modules() if isinstance(m, torch.nn.Conv2d)]
    assert [(c.in_channels, c.out_channels, c.kernel_size, c.stride) for c in convs[::2]] == [
        (4, 32, (4, 4), (2, 2)),
        (32, 32, (4, 4), (2, 2)),
        (32, 64, (4, 4), (2, 2)),
        (64, 128, (4, 4), (2, 2)),
        (128, 128, (4, 4), (2, 2)),
        (128, 128, (4, 4), (2, 2)),
        (128, 128, (4, 4), (2, 2)),
    ]
    assert all(c.kernel_size == (3, 3) and c.stride == (1, 1) for c in convs[1::2])
    level_inputs = [level[0].in_channels for level in net.decoder] + [net.head[0].in_channels]
    assert level_inputs == [128, 131, 131, 131, 67, 35, 19]
    assert [level[0].out_channels for level in net.decoder] == [128, 128, 128, 64, 32, 16]
    assert all(side[1].bias is None and side[0].out_channels == 3 for side in net.side)
    # Encoder down to 1 x 1.
    x = torch.rand(1, 4, 128, 128)
    for stage in net.encoder:
        x = stage(x)
    assert x.shape == (1, 128, 1, 1)


def test_bad_target_is_refused() -> None:
    with pytest.raises(ValueError, match="target must be one of .*got 'gray'"):
        EncoderDecoder(target="gray")  # type: ignore[arg-type]


# --- the pose network ---


def _features(n: int, seed: int) -> torch.Tensor:
    """Features [n, 4, 128, 32] whose channels differ in level as a drop's do (the mics hear it louder or
    softer), so that which channel is which matters."""
    g = torch.Generator().manual_seed(seed)
    return 0.3 * torch.rand(n, 4, 128, 32, generator=g) + torch.rand(n, 4, 1, 1, generator=g)


def _randomized(seed: int) -> PoseNet:
    """A small ``PoseNet`` with seeded random weights (random BatchNorm scales and shifts too), its
    BatchNorm statistics those of random features, in eval mode: no symmetry of the weights can hide a
    broken mirror, and its output follows its input."""
    torch.manual_seed(seed)
    net = PoseNet(width=8, hidden=32)
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.weight.copy_(0.5 + torch.rand(m.weight.shape, generator=g))
                m.bias.copy_(0.1 * torch.randn(m.bias.shape, generator=g))
                m.momentum = 1.0  # the statistics of the next batch
        net.train()(_features(16, 100 + seed))
    return net.eval()


def test_pose_net_output_and_size() -> None:
    net = PoseNet().eval()
    # Trunk 79,112 (BatchNorm of the input, six convolutions with their BatchNorms), head 1536 -> 256 -> 13.
    assert parameter_count(net) == 475_925
    assert len(RAW_ENTRIES) == len(POSE_LAYOUT) == 13
    with torch.no_grad():
        features = torch.rand(3, 4, 128, 128)
        raw = net(features)  # the whole window: the first 32 frames are read
        assert raw.shape == (3, 13)
        later = features.clone()
        later[:, :, :, 32:] = torch.rand(3, 4, 128, 96)
        assert torch.equal(net(later), raw) and torch.equal(net(features[:, :, :, :32]), raw)
        out = net.bundle_output(raw)
    assert out.shape == (3, 13) and torch.all(out[:, 2] > 0)  # a variance
    np.testing.assert_allclose(out[:, 7:10].sum(dim=1).numpy(), 1.0, rtol=1e-6)  # shape probabilities
    np.testing.assert_allclose(out[:, 10:13].sum(dim=1).numpy(), 1.0, rtol=1e-6)  # up-axis probabilities
    np.testing.assert_allclose(out[:, 0:2].numpy(), 0.05 * raw[:, 0:2].numpy(), rtol=1e-6)  # metres
    np.testing.assert_allclose(out[:, 2].numpy(), 0.05**2 * np.exp(raw[:, 2].numpy()), rtol=1e-5)
    smaller = PoseNet(width=8, hidden=32, frames=16)
    assert parameter_count(smaller) < parameter_count(net) / 10


def test_pose_net_refuses_features_it_cannot_read() -> None:
    net = PoseNet(frames=32).eval()
    with pytest.raises(ValueError, match="features of 31 frames, the network reads the first 32"):
        net(torch.rand(1, 4, 128, 31))
    with pytest.raises(ValueError, match="features of 3 channels x 128 mel bands, the network takes 4 x 128"):
        net(torch.rand(1, 3, 128, 128))
    with pytest.raises(ValueError, match="frames must be at least 1, got 0"):
        PoseNet(frames=0)
    with pytest.raises(ValueError, match="position_scale must be > 0 m, got 0"):
        PoseNet(position_scale=0.0)


def test_unmirror_twice_is_the_identity_and_flips_what_it_says() -> None:
    raw = torch.randn(5, 13, dtype=torch.float64)
    for flip_x in (False, True):
        for flip_y in (False, True):
            once = unmirror(raw, flip_x, flip_y)
            assert torch.equal(unmirror(once, flip_x, flip_y), raw)
            sign = (once / raw)[0].round().tolist()
            one_mirror = flip_x != flip_y
            assert sign[0] == (-1 if flip_x else 1) and sign[1] == (-1 if flip_y else 1)
            # The sines of 2 yaw and 4 yaw turn with one mirror; two make a half turn, which keeps them.
            assert sign[4] == sign[6] == (-1 if one_mirror else 1)
            assert sign[2] == sign[3] == sign[5] == 1 and sign[7:] == [1] * 6


def test_mirrors_of_the_default_box() -> None:
    views = mirrors(boombox_rs.BoxDescription())
    assert [(v.channels, v.flip_x, v.flip_y) for v in views] == [
        ((0, 1, 2, 3), False, False),
        ((2, 1, 0, 3), True, False),
        ((0, 3, 2, 1), False, True),
        ((2, 3, 0, 1), True, True),
    ]
    # A mic off the centre of its wall: no mirror image of the box sounds like the box.
    skewed = boombox_rs.BoxDescription(mics=boombox_rs.MicLayout(mics=[{}, {"along": 0.03}, {}, {}]))
    assert [(v.flip_x, v.flip_y) for v in mirrors(skewed)] == [(False, False)]


def test_views_of_the_box_are_the_box_its_half_turn_and_its_mirrors() -> None:
    box = boombox_rs.BoxDescription()
    views = mirrors(box)
    assert views_of(box, 1) == views[:1] and views_of(box, 4) == views
    assert [(v.channels, v.flip_x, v.flip_y) for v in views_of(box, 2)] == [
        ((0, 1, 2, 3), False, False),
        ((2, 3, 0, 1), True, True),
    ]
    skewed = boombox_rs.BoxDescription(mics=boombox_rs.MicLayout(mics=[{}, {"along": 0.03}, {}, {}]))
    assert views_of(skewed, 1) == views[:1]
    with pytest.raises(ValueError, match="2 views need a mic layout symmetric in x and y"):
        views_of(skewed, 2)
    with pytest.raises(ValueError, match="views must be one of"):
        views_of(box, 3)


def test_folding_the_batchnorms_keeps_the_function() -> None:
    net = _randomized(3)
    with torch.no_grad():
        for m in net.modules():  # running statistics away from the identity, so the fold has work to do
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.5, 0.5)
                m.running_var.uniform_(0.5, 2.0)
    net.eval()
    fused = net.fused()
    kinds = [type(m).__name__ for m in fused.modules()]
    assert kinds.count("BatchNorm2d") == 1, "only the input's BatchNorm stays (no convolution before it)"
    assert fused.frames == net.frames
    x = torch.rand(3, 4, 128, 40)
    with torch.no_grad():
        assert torch.allclose(fused(x), net(x), atol=1e-5, rtol=1e-4)
    assert net.training is False and sum(isinstance(m, torch.nn.BatchNorm2d) for m in net.modules()) == 7


def _mirrored(output: torch.Tensor, flip_x: bool, flip_y: bool) -> torch.Tensor:
    """A bundle output [B, 13] as the mirror image of the box would show it."""
    sign = torch.ones(13, dtype=output.dtype)
    sign[0] = -1.0 if flip_x else 1.0
    sign[1] = -1.0 if flip_y else 1.0
    if flip_x != flip_y:
        sign[4] = sign[6] = -1.0
    return output * sign


def test_the_ensemble_on_all_four_views_is_mirror_equivariant() -> None:
    views = mirrors(boombox_rs.BoxDescription())
    members = [_randomized(seed) for seed in (1, 2)]
    ensemble = PoseEnsemble(members, views).eval()
    features = _features(3, 0)
    with torch.no_grad():
        out = ensemble(features)
        assert out.shape == (3, 13)
        # Not symmetric by accident: the centre and the sines are away from 0.
        assert torch.all(out[:, 0].abs() > 2e-4) and torch.all(out[:, 4].abs() > 2e-3), out
        for view in views[1:]:
            got = ensemble(features[:, list(view.channels)])
            want = _mirrored(out, view.flip_x, view.flip_y)
            np.testing.assert_allclose(got.numpy(), want.numpy(), rtol=1e-5, atol=1e-7)
        # One view only: no such symmetry (the test above can fail).
        plain = PoseEnsemble(members, views[:1]).eval()
        x_mirror = plain(features[:, list(views[1].channels)])
        assert not torch.allclose(x_mirror, _mirrored(plain(features), True, False), atol=1e-4)


def test_the_ensemble_averages_its_passes_and_adds_their_scaled_spread() -> None:
    views = mirrors(boombox_rs.BoxDescription())
    members = [_randomized(seed) for seed in (3, 4)]
    features = _features(2, 1)
    with torch.no_grad():
        single = PoseEnsemble(members[:1], views[:1]).eval()
        np.testing.assert_array_equal(single(features).numpy(), members[0].bundle_output(members[0](features)).numpy())
        ensemble = PoseEnsemble(members, views).eval()
        passes = ensemble.passes(features)
        out = ensemble(features)
    assert passes.shape == (8, 2, 13)
    p = passes.numpy().astype(np.float64)
    np.testing.assert_allclose(
        out[:, [0, 1, *range(3, 13)]].numpy(), p.mean(axis=0)[:, [0, 1, *range(3, 13)]], rtol=1e-5
    )
    spread = p[:, :, 0:2].var(axis=0).mean(axis=1)
    np.testing.assert_allclose(out[:, 2].numpy(), p[:, :, 2].mean(axis=0) + spread, rtol=1e-5)
    assert np.all(spread > 0)
    # The calibrated variance: the scale multiplies the variance it reports, and nothing else.
    scaled = PoseEnsemble(members, views, variance_scale=0.25).eval()
    with torch.no_grad():
        got = scaled(features)
    np.testing.assert_allclose(got[:, 2].numpy(), 0.25 * out[:, 2].numpy(), rtol=1e-6)
    assert torch.equal(got[:, [0, 1, *range(3, 13)]], out[:, [0, 1, *range(3, 13)]])
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="the variance scale must be finite and > 0"):
            scaled.set_variance_scale(bad)
    with pytest.raises(ValueError, match="at least one network"):
        PoseEnsemble([], views)
    with pytest.raises(ValueError, match="at least one view"):
        PoseEnsemble(members, [])


def test_mirror_batch_mirrors_only_the_chosen_samples() -> None:
    view = Mirror((2, 1, 0, 3), True, False)
    features = torch.rand(3, 4, 8, 8)
    targets = {"xy": torch.tensor([[0.01, 0.02], [0.03, -0.04], [-0.05, 0.06]]), "yaw": torch.tensor([0.1, 0.2, 0.3])}
    which = torch.tensor([False, True, False])
    f, t = mirror_batch(features, targets, view, which)
    assert torch.equal(f[[0, 2]], features[[0, 2]]) and torch.equal(f[1], features[1][[2, 1, 0, 3]])
    np.testing.assert_allclose(t["xy"].numpy(), [[0.01, 0.02], [-0.03, -0.04], [-0.05, 0.06]], rtol=1e-6)
    assert t["yaw"].tolist() == pytest.approx([0.1, -0.2, 0.3])
    assert targets["xy"][1, 0] == pytest.approx(0.03), "the caller's targets are left alone"
    both = Mirror((2, 3, 0, 1), True, True)
    _, t = mirror_batch(features, targets, both, torch.tensor([True, False, False]))
    assert t["xy"][0].tolist() == pytest.approx([-0.01, -0.02]) and t["yaw"][0] == pytest.approx(0.1)


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> BoomboxData:
    return BoomboxData(shared_dataset(tmp_path_factory.getbasetemp()))


def test_pose_targets_of_real_samples(data: BoomboxData) -> None:
    targets = PoseTargets.of(data.samples, data.box)
    n = len(data)
    assert targets.xy.shape == (n, 2) and targets.up_alike.shape == (n, 3) and targets.square.shape == (n,)
    faces = [s["truth"]["face_up"] for s in data.samples]
    shapes = [s["shape"] for s in data.samples]
    np.testing.assert_allclose(targets.xy, [[s["truth"]["x"], s["truth"]["y"]] for s in data.samples], atol=1e-7)
    assert targets.shape.tolist() == [["cube", "small_cuboid", "large_cuboid"].index(s) for s in shapes]
    assert targets.up.tolist() == ["xyz".index(f[1]) for f in faces]
    for shape, face, alike, square in zip(shapes, faces, targets.up_alike, targets.square, strict=True):
        if shape == "cube":  # every face looks alike from above, every footprint is square
            assert alike.all() and square
        else:  # a cuboid: square only standing on its end; its two long sides look alike
            standing = face[1] == "x"
            assert bool(square) == standing, (shape, face)
            assert alike.tolist() == ([True, False, False] if standing else [False, True, True]), (shape, face)
    # The shared data set has both kinds of cuboid footprint, so the test above saw both.
    assert {f[1] == "x" for s, f in zip(shapes, faces, strict=True) if s != "cube"} == {True, False}
    batch = targets.batch(np.array([0, 2]))
    assert batch["xy"].dtype == torch.float32 and batch["shape"].dtype == torch.int64
    assert torch.equal(batch["square"], torch.from_numpy(targets.square[[0, 2]]))
    no_truth = [dict(data.samples[0], truth=None)]
    with pytest.raises(ValueError, match="has no truth pose or shape"):
        PoseTargets.of(no_truth, data.box)


def test_pose_loss_is_finite_and_its_up_term_ignores_a_cube(data: BoomboxData) -> None:
    targets = PoseTargets.of(data.samples, data.box)
    cube = int(np.flatnonzero(targets.shape == 0)[0])
    lying = int(np.flatnonzero((targets.shape == 2) & ~targets.square)[0])
    rows = np.array([cube, lying])
    batch = targets.batch(rows)
    raw = torch.randn(2, 13, generator=torch.Generator().manual_seed(5)) * 3
    terms = pose_loss(raw, batch, 0.05)
    assert set(terms) == {"centre", "variance", "yaw", "shape", "up", "loss"}
    assert all(math.isfinite(float(v)) for v in terms.values())
    # The cube's up term is 0 whatever its logits; the lying cuboid's is -log P(up is y or z).
    for logits in ([9.0, -9.0, 0.0], [0.0, 0.0, 0.0], [-5.0, 7.0, 1.0]):
        raw_cube = raw.clone()
        raw_cube[0, 10:13] = torch.tensor(logits)
        up = pose_loss(raw_cube[:1], targets.batch(rows[:1]), 0.05)["up"]
        assert abs(float(up)) < 1e-6, logits
    p = torch.softmax(raw[1, 10:13], dim=0)
    want = -math.log(float(p[1] + p[2]))
    assert float(pose_loss(raw[1:], targets.batch(rows[1:]), 0.05)["up"]) == pytest.approx(want, rel=1e-5)
    # The centre term is the squared error in units of the position scale.
    exact = raw.clone()
    exact[:, 0:2] = batch["xy"] / 0.05
    assert float(pose_loss(exact, batch, 0.05)["centre"]) == pytest.approx(0.0, abs=1e-10)
    exact[0, 0] += 2.0
    assert float(pose_loss(exact, batch, 0.05)["centre"]) == pytest.approx(4.0 / 2, rel=1e-6)
    # The loss trains: its gradient reaches every raw entry the targets speak of.
    raw.requires_grad_(True)
    pose_loss(raw, batch, 0.05)["loss"].backward()
    assert raw.grad is not None and torch.all(raw.grad[:, :10].abs().sum(dim=0) > 0)
