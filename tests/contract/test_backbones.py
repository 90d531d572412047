"""Every backbone config builds a frozen feature extractor that keeps its contract (random weights, offline)."""

from __future__ import annotations

import pytest
import torch

from pairint.features.appearance import backbone_config, backbone_flops, backbone_names, build_backbone

NAMES = [n for n in backbone_names() if n != "none"]


def test_every_paper_backbone_has_a_config():
    assert {"none", "mobilenetv3", "efficientnet_v2_s", "resnet18", "vgg16", "alexnet",
            "efficientnet_lite0"} <= set(backbone_names())


# The heaviest (7.7 and 5.7 GFLOPs a crop) run with batch 1; on 2 idle CPU cores each module then takes
# ~1.5 s, so none is marked slow.
HEAVY = {"vgg16", "efficientnet_v2_s"}


@pytest.fixture(scope="module", params=NAMES)
def built(request):
    cfg = backbone_config(request.param, ["pretrained=false"])
    torch.manual_seed(0)
    return cfg, build_backbone(cfg)


def _inputs(bb, seed: int) -> torch.Tensor:
    batch = 1 if bb.name in HEAVY else 2
    return torch.randn((batch, *bb.input_size), generator=torch.Generator().manual_seed(seed))


def test_output_shape_finite_and_no_grad(built):
    cfg, bb = built
    x = _inputs(bb, 0)
    out = bb(x)
    assert out.shape == (len(x), cfg.feature_dim)
    assert bb.feature_dim == cfg.feature_dim
    assert torch.isfinite(out).all()
    assert not out.requires_grad
    assert not any(p.requires_grad for p in bb.parameters())


def test_stays_in_eval_mode_and_is_deterministic(built):
    _, bb = built
    bb.train()  # a Lightning module switching to training must not unfreeze BatchNorm/Dropout
    assert not bb.training and not any(m.training for m in bb.modules())
    x = _inputs(bb, 1)
    with torch.inference_mode():
        first, second = bb(x), bb(x)
        other = bb(_inputs(bb, 2))
    assert torch.equal(first, second)
    assert not torch.allclose(first, other)


def test_random_weights_are_tagged(built):
    cfg, bb = built
    assert bb.weights_source == "random" and not bb.pretrained and bb.weights_file is None
    assert len(bb.mean) == 3 and len(bb.std) == 3 and all(s > 0 for s in bb.std)
    assert bb.input_size == (3, cfg.crop_size, cfg.crop_size)
    assert 0.0 <= bb.crop_padding == cfg.crop_padding < 1.0
    assert cfg.batch_size >= 1 and len(cfg.relation_hidden_dims) == 3


def test_flops_positive(built):
    _, bb = built
    assert backbone_flops(bb) > 0


def test_none_has_no_model():
    cfg = backbone_config("none")
    assert cfg.feature_dim == 0
    with pytest.raises(ValueError, match="no appearance model"):
        build_backbone(cfg)
