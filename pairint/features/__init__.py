"""Pair features: Stage 1 geometry, optical flow with ego-motion compensation, Stage 2 geometric-motion
features, track motion, appearance, and the cache that stores them."""
