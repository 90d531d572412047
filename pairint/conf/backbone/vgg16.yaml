# VGG-16 with torchvision's ImageNet weights (timm tag tv_in1k). Only .features runs (then global average
# pooling, 512-D); the fully connected head is never used, so its layout may differ in a weights file.
name: vgg16
library: timm
model: vgg16.tv_in1k
model_kwargs: {}
pretrained: true
weights: null
weights_cache:
  - timm:vgg16.tv_in1k
  - torchvision:VGG16_Weights.IMAGENET1K_V1
crop_size: 112           # released per-backbone preset (reference notes §4.3)
crop_padding: 0.1
batch_size: 16
feature_dim: 512
relation_hidden_dims: [512, 256, 128]
