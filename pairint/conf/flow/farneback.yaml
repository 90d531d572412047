# Dense optical flow for Stage 2 motion features (pairint.features.flow): the paper's Farneback settings.
# Flow runs from the previous to the current frame and is computed once per frame pair, at `scale`.
backend: farneback
scale: 1.0                 # working scale: frames are turned grey and resized once (1.0 = paper, full size)
compensation: homography   # ego-motion compensation: homography | median | none (see compensation_report)
direction: forward         # forward (the paper's: where the previous frame's pixels went) | backward (laid out
                           # on the current frame, where the boxes are; pairint.features.flow._FlowSection). This
                           # file stays the paper's setting; the default flow (dis.yaml) runs backward
background:                # background = pixels outside every (grown) person box and the image border
  box_margin: 0.15         # each box grows by this fraction of its width / height on every side
  border: 0.03             # fraction of the image width / height left out at each edge (pixels leave the view)
  sample_points: 1500      # about this many background grid points feed the median / homography fit
  min_points: 40           # fewer background points (or homography inliers): fall back (homography -> median -> none)
homography:
  ransac_threshold: 1.0    # RANSAC reprojection threshold, working pixels
  max_iters: 500
  confidence: 0.99
farneback:                 # cv2.calcOpticalFlowFarneback, paper settings
  pyr_scale: 0.5
  levels: 3
  winsize: 15
  iterations: 3
  poly_n: 5
  poly_sigma: 1.2
  flags: 0
