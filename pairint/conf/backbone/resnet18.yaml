# ResNet-18 with torchvision's ImageNet weights (timm tag tv_in1k = the same tensors, same key names).
name: resnet18
library: timm
model: resnet18.tv_in1k
model_kwargs: {}
pretrained: true
weights: null
weights_cache:
  - timm:resnet18.tv_in1k                       # HF hub cache, then torch hub checkpoints/resnet18-f37072fd.pth
  - torchvision:ResNet18_Weights.IMAGENET1K_V1
crop_size: 112           # released per-backbone preset (reference notes §4.3)
crop_padding: 0.1
batch_size: 32
feature_dim: 512
relation_hidden_dims: [128, 64, 32]
