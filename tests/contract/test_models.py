"""Contract tests over every registered network: shapes, gradients reach every parameter, no NaNs, and
pair symmetry f(A, B) == f(B, A)."""

import pytest
import torch

from pairint.models.components import GeometricMotionMLP, RelationNet, Stage1Net

B = 8


def _stage1():
    return Stage1Net(7, (32, 16), 0.1), lambda: (torch.randn(B, 7),), None


def _mlp():
    return GeometricMotionMLP(10, (256, 128), 3, 0.3), lambda: (torch.randn(B, 10),), None


def _relation(spatial):
    def inputs():
        return torch.randn(B, 64), torch.randn(B, 64), torch.randn(B, spatial)

    return RelationNet(64, spatial, (64, 32, 16), 3, 0.3), inputs, (1, 0)


MODELS = {"stage1_reweight_mlp": _stage1, "geometric_motion_mlp": _mlp,
          "relation_net": lambda: _relation(10), "relation_net_appearance_only": lambda: _relation(0)}


@pytest.mark.parametrize("name", sorted(MODELS))
def test_forward_backward_contract(name):
    torch.manual_seed(0)
    net, inputs, _ = MODELS[name]()
    x = inputs()
    out = net(*x)
    assert out.shape == (B, 2 if name.startswith("stage1") else 3)
    assert torch.isfinite(out).all()
    out.sum().backward()
    for pname, p in net.named_parameters():
        assert p.grad is not None and torch.isfinite(p.grad).all(), pname
        assert p.grad.abs().sum() > 0, f"{pname} gets no gradient"


# networks that see the two persons separately; the others take pair features that are symmetric by
# construction (tested in the feature tests)
PERSON_ORDERED = sorted(name for name in MODELS if MODELS[name]()[2] is not None)


@pytest.mark.parametrize("name", PERSON_ORDERED)
def test_pair_symmetry(name):
    torch.manual_seed(0)
    net, inputs, swap = MODELS[name]()
    net.eval()
    x = list(inputs())
    y = list(x)
    y[swap[0]], y[swap[1]] = x[swap[1]], x[swap[0]]
    assert torch.equal(net(*x), net(*y))


def test_paper_relation_width_and_small_mlp():
    net = RelationNet(256, 10, (512, 256, 128), 3)
    assert net.relation_dim == 1152  # 4 * 256 + 128, paper Linear(1152 -> 512)
    mlp = GeometricMotionMLP(10)
    assert sum(p.numel() for p in mlp.parameters()) < 100_000
    s1 = Stage1Net()
    # 21 reweighting + 818 MLP parameters (reference notes 3.1)
    assert sum(p.numel() for p in s1.parameters()) == 839
