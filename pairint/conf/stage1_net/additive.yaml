# @package model.net
# Stage 1 network (the default): a generalised additive model, one piecewise-linear shape function per feature,
# constant beyond `clamp` standard deviations. No feature interactions and no extrapolation, so it carries
# over to cameras it never saw (README, cross-domain matrix). `stage1_net=mlp` is the paper's network.
_target_: pairint.models.components.additive.Stage1Additive
in_dim: ???       # from the table
knots: 5         # 1.5 standard deviations apart: smoother shapes carry over better than 9 (CAVIAR leave-one-scene-out
                 # pair F1 0.816 mean over 3 seeds against 0.778, and the cross-domain matrix; docs/results.md)
clamp: 3.0
