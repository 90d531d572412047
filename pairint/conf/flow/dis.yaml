# Dense optical flow for Stage 2 motion features (pairint.features.flow): OpenCV's DIS flow, the fast
# choice for the robot. Same keys as farneback.yaml. At 648x486, one core: ultrafast @ 0.5 ~1 ms per frame
# (Farneback @ 1.0: ~70 ms); on real pixels (PETS2009) its person-motion error is within ~0.15 px of
# full-size Farneback; fast @ 0.5 was both slower and worse, medium @ 0.5 (~8 ms) matches Farneback.
backend: dis
scale: 0.5                 # working scale: frames are turned grey and resized once
compensation: homography   # ego-motion compensation: homography | median | none (see compensation_report)
direction: backward        # backward (laid out on the current frame, where the boxes are) | forward (the paper's:
                           # where the previous frame's pixels went; pairint.features.flow._FlowSection). The demo's
                           # 6-fold cv, seeds 42 / 59 / 108, forward -> backward: toward / away walking F1 0.666 ->
                           # 0.688 (means; every seed gains), pooled macro F1 79.0 -> 79.4 (docs/results.md, "The demo scenes").
                           # Checkpoints keep the direction they were trained with (forward before the key)
background:                # background = pixels outside every (grown) person box and the image border
  box_margin: 0.15         # each box grows by this fraction of its width / height on every side
  border: 0.03             # fraction of the image width / height left out at each edge (pixels leave the view)
  sample_points: 1500      # about this many background grid points feed the median / homography fit
  min_points: 40           # fewer background points (or homography inliers): fall back (homography -> median -> none)
homography:
  ransac_threshold: 1.0    # RANSAC reprojection threshold, working pixels
  max_iters: 500
  confidence: 0.99
dis:                       # cv2.DISOpticalFlow
  preset: ultrafast        # ultrafast | fast | medium
  overrides: {}            # e.g. {finest_scale: 1, patch_size: 8, variational_refinement_iterations: 5}
