# MobileNetV3-Small (paper Table I "mobilenet_v3_s"). timm's mobilenetv3_small_100 is the same network as
# torchvision's mobilenet_v3_small (torchvision's checkpoint maps onto it tensor by tensor, identical output)
# once BatchNorm eps is torchvision's 1e-3.
name: mobilenetv3
library: timm
model: mobilenetv3_small_100
model_kwargs: {bn_eps: 0.001}
pretrained: true
weights: null            # local .pth/.safetensors state dict (torchvision's or timm's layout)
weights_cache:           # looked up in order when weights is null; never downloaded
  - torchvision:MobileNet_V3_Small_Weights.IMAGENET1K_V1   # the paper's weights
crop_size: 224           # released per-backbone preset (reference notes §4.3)
crop_padding: 0.1        # fraction of the box width/height added on each side
batch_size: 32
feature_dim: 576
relation_hidden_dims: [256, 128, 64]
