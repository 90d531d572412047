"""Contract tests over every registered network (pairint.models.components.NETWORKS): output shape, finite
outputs, gradients reach every parameter, a checkpoint written from the training LightningModule loads into
the runtime's plain predictor (pairint.models.checkpoints) with the same outputs, and pair symmetry
f(A, B) == f(B, A) for the networks that see the two persons."""

from __future__ import annotations

import lightning as L
import numpy as np
import pytest
import torch

from pairint.models.calibration import Calibration
from pairint.models.checkpoints import CheckpointError, load_predictor
from pairint.models.components import (
    NETWORKS,
    GeometricMotionMLP,
    RelationNet,
    Stage1Additive,
    Stage1Net,
    build_network,
)
from pairint.models.predictors import Stage1Predictor, Stage2Predictor
from pairint.models.stage1_module import Stage1Module
from pairint.models.stage2_module import Stage2Module

B = 8


def _stage1_case():
    net = Stage1Net(7, (32, 16), 0.1)
    return net, lambda g: (torch.randn(B, 7, generator=g),), Stage1Module, 2


def _additive_case():
    net = Stage1Additive(7, 9, 3.0)
    return net, lambda g: (torch.randn(B, 7, generator=g),), Stage1Module, 2


def _mlp_case():
    net = GeometricMotionMLP(10, (64, 32), 3, 0.3)
    return net, lambda g: (torch.randn(B, 10, generator=g), torch.zeros(B, 0), torch.zeros(B, 0)), Stage2Module, 3


def _relation_case(spatial: int):
    def make():
        net = RelationNet(64, spatial, (64, 32, 16), 3, 0.3)
        return net, lambda g: (torch.randn(B, spatial, generator=g), torch.randn(B, 64, generator=g),
                               torch.randn(B, 64, generator=g)), Stage2Module, 3
    return make


# case -> (registry name, builder of (net, inputs(generator), module class, output width))
CASES = {
    "stage1_mlp": ("stage1_mlp", _stage1_case),
    "stage1_additive": ("stage1_additive", _additive_case),
    "geometric_motion_mlp": ("geometric_motion_mlp", _mlp_case),
    "relation_net": ("relation_net", _relation_case(10)),
    "relation_net_appearance_only": ("relation_net", _relation_case(0)),
}
PREDICTOR_OF = {Stage1Module: Stage1Predictor, Stage2Module: Stage2Predictor}  # training -> runtime
# networks taking (spatial, app_a, app_b): swapping the persons must not change the output
PERSON_ORDERED = ["relation_net", "relation_net_appearance_only"]


def test_every_registered_network_has_a_contract_case():
    assert set(NETWORKS) == {name for name, _ in CASES.values()}


def _standardised(net, inputs):
    """Non-trivial standardisation statistics, so that the round trip also checks the buffers."""
    spatial = inputs[0]
    if spatial.shape[1]:
        net.set_standardisation(spatial.mean(0) + 0.5, spatial.std(0) * 2)
    return net


@pytest.mark.parametrize("case", sorted(CASES))
def test_forward_backward_contract(case):
    torch.manual_seed(0)
    net, inputs, _, width = CASES[case][1]()
    x = inputs(torch.Generator().manual_seed(1))
    out = net(*x)
    assert out.shape == (B, width)
    assert torch.isfinite(out).all()
    out.sum().backward()
    for pname, p in net.named_parameters():
        assert p.grad is not None and torch.isfinite(p.grad).all(), pname
        assert p.grad.abs().sum() > 0, f"{pname} gets no gradient"


@pytest.mark.parametrize("case", sorted(CASES))
def test_checkpoint_round_trip_gives_the_same_outputs(case, tmp_path):
    torch.manual_seed(0)
    net, inputs, module_cls, _ = CASES[case][1]()
    x = inputs(torch.Generator().manual_seed(2))
    module = module_cls(net=_standardised(net, x))
    with torch.no_grad():  # one training step's worth of change, so the weights are not the init's
        for p in module.parameters():
            p.add_(0.01 * torch.randn_like(p))
    module.eval()
    path = tmp_path / "net.ckpt"
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams),
                "pairint": {"kind": module.KIND, "format": 1}}, path)
    loaded = load_predictor(PREDICTOR_OF[module_cls], path)
    assert type(loaded) is PREDICTOR_OF[module_cls] and not isinstance(loaded, L.LightningModule)
    assert type(loaded.net) is type(net) and loaded.hparams["net"] == net.build_config
    with torch.no_grad():
        assert torch.equal(module(*x), loaded(*x))


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_column_constant_in_training_does_not_move_the_output(case):
    # (a camera whose every box failed the ground-plane check gives its ground columns as 0): a new dataset's
    # values there must not reach the network through the untrained weights, scaled by 1 / a tiny spread
    torch.manual_seed(0)
    net, inputs, _, _ = CASES[case][1]()
    x = inputs(torch.Generator().manual_seed(4))
    if x[0].shape[1] == 0:
        pytest.skip("no standardised inputs (appearance only)")
    with torch.no_grad():  # away from the init (the additive network starts at 0 everywhere)
        for p in net.parameters():
            p.add_(0.1 * torch.randn_like(p))
    spatial = x[0].clone()
    spatial[:, 0] = 0.0
    std = spatial.std(0)
    assert std[0] == 0
    net.set_standardisation(spatial.mean(0), std)
    net.eval()
    moved = spatial.clone()
    moved[:, 0] = 3.0
    with torch.no_grad():
        assert torch.equal(net(spatial, *x[1:]), net(moved, *x[1:]))
        assert not torch.equal(net(spatial, *x[1:]), net(spatial + 3.0, *x[1:]))  # the other columns count


@pytest.mark.parametrize("case", PERSON_ORDERED)
def test_pair_symmetry(case):
    torch.manual_seed(0)
    net, inputs, _, _ = CASES[case][1]()
    net.eval()
    spatial, a, b = inputs(torch.Generator().manual_seed(3))
    assert torch.equal(net(spatial, a, b), net(spatial, b, a))


def test_build_network_fills_sizes_and_names_bad_keys():
    cfg = {"_target_": "pairint.models.components.reweight_mlp.Stage1Net", "in_dim": "???",
           "hidden_dims": [8], "dropout": 0.0}
    net = build_network(cfg, in_dim=5)
    assert net(torch.zeros(2, 5)).shape == (2, 2) and net.build_config["in_dim"] == 5
    with pytest.raises(ValueError, match=r"model\.net: \['in_dim'\] must be set"):
        build_network(cfg)
    with pytest.raises(ValueError, match=r"model\.net: .*Stage1Net has no argument\(s\) \['widths'\]"):
        build_network({**cfg, "widths": [3]}, in_dim=5)
    with pytest.raises(ValueError, match=r"model\.net: _target_='os\.system' is not a registered network"):
        build_network({"_target_": "os.system", "command": "true"})
    with pytest.raises(ValueError, match=r"nested key '_target_' refused"):
        build_network({**cfg, "hidden_dims": {"_target_": "os.getcwd"}}, in_dim=5)


def test_paper_sizes():
    assert RelationNet(256, 10, (512, 256, 128), 3).relation_dim == 1152  # 4 * 256 + 128, paper Linear(1152 -> 512)
    # 21 reweighting + 818 MLP parameters (reference notes 3.1)
    assert sum(p.numel() for p in Stage1Net().parameters()) == 839


def _saved(tmp_path, module, **hparams_patch):
    hp = {**dict(module.hparams), **hparams_patch}
    path = tmp_path / "m.ckpt"
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": hp,
                "pairint": {"kind": module.KIND, "format": 1}}, path)
    return path


def test_a_checkpoint_naming_an_unregistered_target_is_refused(tmp_path):
    module = Stage1Module(net=Stage1Net(7))
    evil = {"_target_": "os.system", "command": "touch pwned"}
    path = _saved(tmp_path, module, net=evil)
    with pytest.raises(CheckpointError, match=rf"checkpoint={path}: hyper_parameters\.net: _target_='os\.system'"):
        load_predictor(Stage1Predictor, path)
    nested = {**module.hparams["net"], "hidden_dims": {"_target_": "os.system", "command": "touch pwned"}}
    with pytest.raises(CheckpointError, match=rf"checkpoint={path}: .*nested key '_target_' refused"):
        load_predictor(Stage1Predictor, _saved(tmp_path, module, net=nested))
    assert not (tmp_path / "pwned").exists()


def test_old_checkpoints_without_a_net_config_still_load(tmp_path):
    """Files written before networks were injected: hparams in_dim / hidden_dims / dropout (Stage 1) or
    spatial_dim / person_dim / hidden_dims (Stage 2, standardisation buffers at the module's top level)."""
    torch.manual_seed(0)
    new1 = Stage1Module(net=Stage1Net(7, (8,), 0.0))
    hp1 = {k: v for k, v in new1.hparams.items() if k != "net"} | {"in_dim": 7, "hidden_dims": [8], "dropout": 0.0}
    p1 = tmp_path / "old1.ckpt"
    torch.save({"state_dict": new1.state_dict(), "hyper_parameters": hp1}, p1)  # no "pairint" kind: older still
    x = torch.randn(4, 7)
    new1.eval()
    assert torch.equal(load_predictor(Stage1Predictor, p1)(x), new1(x))

    rel = RelationNet(16, 3, (16, 8, 4), 3, 0.0)
    rel.set_standardisation(torch.tensor([1.0, 2.0, 3.0]), torch.tensor([2.0, 2.0, 2.0]))
    new2 = Stage2Module(net=rel).eval()
    state = {k: v for k, v in new2.state_dict().items() if k not in ("net.mean", "net.std")}
    state["mean"], state["std"] = rel.mean.clone(), rel.std.clone()
    hp2 = {k: v for k, v in new2.hparams.items() if k != "net"} | {
        "spatial_dim": 3, "person_dim": 16, "hidden_dims": [16, 8, 4], "mlp_hidden_dims": [8], "dropout": 0.0}
    p2 = tmp_path / "old2.ckpt"
    torch.save({"state_dict": state, "hyper_parameters": hp2, "pairint": {"kind": "stage2", "format": 1}}, p2)
    old2 = load_predictor(Stage2Predictor, p2)
    s, a, b = torch.randn(5, 3), torch.randn(5, 16), torch.randn(5, 16)
    assert isinstance(old2.net, RelationNet) and torch.equal(old2(s, a, b), new2(s, a, b))


def test_additive_shape_functions_interpolate_their_knot_values():
    # each feature's term is its knot value at a knot, the straight line between two knots, and the outer
    # knot's value past the ends; the logit is their sum plus the bias
    net = Stage1Additive(2, 3, 2.0)  # knots at -2, 0, 2 (identity standardisation)
    with torch.no_grad():
        net.values.copy_(torch.tensor([[1.0, -1.0, 3.0], [0.0, 2.0, 2.0]]))
        net.bias.fill_(0.5)
        x = torch.tensor([[-2.0, 0.0], [-1.0, 1.0], [1.5, -5.0], [9.0, 2.0]])
        terms = net.shape_terms(x)
        logits = net(x)
    expected = torch.tensor([[1.0, 2.0], [0.0, 2.0], [2.0, 0.0], [3.0, 2.0]])
    torch.testing.assert_close(terms, expected)
    torch.testing.assert_close(logits[:, 1] - logits[:, 0], expected.sum(1) + 0.5)


def test_the_runtime_predictor_keeps_the_class_mask_and_drops_only_training_state(tmp_path):
    # a CAVIAR-trained Stage 2 (no sitting) with focal-loss class weights: the runtime predictor never predicts
    # the untrained class, ignores the loss's buffer, and refuses any other entry its network does not have
    torch.manual_seed(0)
    module = Stage2Module(net=GeometricMotionMLP(4, (8,), 3, 0.0), class_weights=[1.0, 0.5, 2.0],
                          trained_classes=[0, 1]).eval()
    assert "loss.alpha" in module.state_dict() and "class_mask" in module.state_dict()
    path = _saved(tmp_path, module)
    loaded = load_predictor(Stage2Predictor, path)
    x = torch.randn(64, 4) * 5
    assert torch.equal(loaded.predict_proba(x), module.predict_proba(x))
    assert (loaded.predict_proba(x)[:, 2] == 0).all()
    state = {**module.state_dict(), "net.stray": torch.zeros(1)}
    torch.save({"state_dict": state, "hyper_parameters": dict(module.hparams),
                "pairint": {"kind": "stage2", "format": 1}}, path)
    with pytest.raises(CheckpointError, match=rf"checkpoint={path}: does not fit this version's stage2 model "
                                              r"\(.*net\.stray"):
        load_predictor(Stage2Predictor, path)


def test_a_loaded_stage1_keeps_its_threshold_calibration_and_extras(tmp_path):
    module = Stage1Module(net=Stage1Net(7, (8,), 0.0)).eval()
    module.threshold = 0.37
    module.calibration = Calibration("platt", a=0.5, b=-1.0)
    module.extra = {"config": {"features": {"set": "scale_free"}}}
    ckpt = {"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams)}
    module.on_save_checkpoint(ckpt)  # what Lightning's checkpointing calls: pairint's entries
    path = tmp_path / "s1.ckpt"
    torch.save(ckpt, path)
    loaded = load_predictor(Stage1Predictor, path)
    torch.save(loaded.checkpoint(), tmp_path / "again.ckpt")  # and the predictor writes what it read
    again = load_predictor(Stage1Predictor, tmp_path / "again.ckpt")
    assert (again.threshold, again.calibration, again.extra) == (loaded.threshold, loaded.calibration, loaded.extra)
    x = torch.randn(16, 7).numpy()
    assert loaded.threshold == 0.37 and loaded.calibration == module.calibration
    assert loaded.extra == {"config": {"features": {"set": "scale_free"}}}
    assert np.array_equal(loaded.predict_proba(x), module.predict_proba(x))
    assert not np.array_equal(loaded.predict_proba(x), loaded.raw_proba(x))  # the calibration is applied
