# OpenCV's HOG + linear SVM people detector (pairint.perception.detectors.HogPersonDetector): offline, no weights.
# Its window is 64x128 px with a person ~96 px tall inside, so smaller people need the frame upscaled
# (PETS 2009 boxes are 75-90 px tall: 2x).
name: hog
kind: hog
upscale: 2.0            # the frame is resized by this before detection; boxes are mapped back
win_stride: [8, 8]      # px at the upscaled size; larger is faster and misses more
padding: [8, 8]
scale: 1.05             # image pyramid step
hit_threshold: 0.0      # SVM margin the sliding window must pass
min_score: 0.3          # detections with a lower SVM score are dropped (and NMS ignores them)
nms_threshold: 0.4      # IoU above which the weaker of two overlapping detections is suppressed
min_height: 40          # px in the original frame: smaller boxes are dropped
max_height: null        # px; null: no limit
box_shrink: 0.1         # fraction trimmed from each side: the window's margin around the person
