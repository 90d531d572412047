# EfficientNetV2-S, the paper's default backbone (torchvision efficientnet_v2_s IMAGENET1K_V1).
# timm's efficientnetv2_s (not tf_efficientnetv2_s, which uses TF "same" padding, nor efficientnetv2_rw_s, a
# different layout) is torchvision's architecture: its checkpoint maps onto it tensor by tensor with identical
# output once BatchNorm eps is torchvision's 1e-3. timm ships no weights for efficientnetv2_s itself.
name: efficientnet_v2_s
library: timm
model: efficientnetv2_s
model_kwargs: {bn_eps: 0.001}
pretrained: true
weights: null
weights_cache:
  - torchvision:EfficientNet_V2_S_Weights.IMAGENET1K_V1
crop_size: 224           # the paper's crop (torchvision evaluates this checkpoint at 384)
crop_padding: 0.1
batch_size: 32
feature_dim: 1280
# released EfficientNet preset (R = 576); the paper text's 1152 would be [512, 256, 128]
relation_hidden_dims: [256, 128, 64]
