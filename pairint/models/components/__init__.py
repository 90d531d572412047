"""Pure ``nn.Module`` networks: no Lightning import here."""

from pairint.models.components.reweight_mlp import FeatureReweighting, Stage1Net
from pairint.models.components.relation_net import GeometricMotionMLP, RelationNet

__all__ = ["FeatureReweighting", "Stage1Net", "RelationNet", "GeometricMotionMLP"]
