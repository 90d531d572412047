# AlexNet (timm has none): torchvision's model and ImageNet weights; .features then global average pooling.
name: alexnet
library: torchvision
model: alexnet
model_kwargs: {}
pretrained: true
weights: null
weights_cache:
  - torchvision:AlexNet_Weights.IMAGENET1K_V1
crop_size: 112           # released per-backbone preset (reference notes §4.3)
crop_padding: 0.1
batch_size: 32
feature_dim: 256
relation_hidden_dims: [256, 128, 64]
