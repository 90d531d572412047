"""Pure ``nn.Module`` networks: no Lightning import here. Importing this package registers every network in
``NETWORKS`` (see registry.py); configs and checkpoints name them by ``_target_``."""

from pairint.models.components.registry import NETWORKS, build_network, network_config, register_network
from pairint.models.components.reweight_mlp import FeatureReweighting, Stage1Net
from pairint.models.components.additive import Stage1Additive
from pairint.models.components.relation_net import GeometricMotionMLP, RelationNet

__all__ = ["NETWORKS", "build_network", "network_config", "register_network", "FeatureReweighting", "Stage1Net", "Stage1Additive",
           "RelationNet", "GeometricMotionMLP"]
