# Stage 2 pair features (pairint.features.motion): the paper's 10-D geometric-motion vector as the paper
# intends it, in units that transfer across cameras, plus track-motion cues (beyond the paper).
# Motion is per SECOND (flow / dt) and per box height: "h/s" below = box heights per second.
set: both                   # geometry [0,1,5,6,7] | motion [2,3,4,8,9] | both (all 10)
eps: 1.0e-5                 # floor of denominators in pixels (box sizes, image height)
clamp: [-10.0, 10.0]        # every feature is clipped to this range (as the reference)
# Stage 2 columns left out by name (pairint.features.pair_features.STAGE2_COLUMN_NAMES; [] = all, the paper's
# 10-D). vertical_dominance (mean |fy| / mean |fx|) says which way a person moves in the image, not whether:
# a walker heading at a steep camera reads like noise on a standing person. Left out, walkers heading toward
# or away from the camera are typed walking more often (demo val, 3 seeds; docs/results.md, "The demo scenes")
exclude: [vertical_dominance]
vertical_dominance:
  eps: 0.02                 # h/s: floor of mean |fx| in mean|fy| / max(mean|fx|, eps), so a static box gives ~0
  max: 10.0
direction:                  # direction consistency R (mean resultant length) over "moving" union pixels
  min_speed: 0.1            # h/s: a pixel is moving above this (~1 px/frame for a 150 px person at 15 fps,
                            # the reference's 1 px threshold on JRDB)
  min_pixels: 10            # R = 0 with fewer moving (working-scale) pixels than this ...
  min_fraction: 0.02        # ... or than this fraction of the union (so the rule does not depend on scale)
  level_ratio: 1.25         # box height / image height snaps to powers of this for the threshold (<= 12 % off);
                            # each distinct snapped value costs 3 integral images per frame
  stride: 2                 # R uses every stride-th pixel (image coordinates); flow is smooth over several
                            # pixels, so 2 matches 1 (the reference: every pixel) at a quarter of the cost
synchrony:                  # 1 - clip(|a - b| / norm, 0, 1) per cue, weighted geometric mean (reference §2.6)
  weights: {flow_mean: 0.4, flow_std: 0.3, aspect: 0.2, vertical_dominance: 0.1}
  # Normalisers for OUR units (h/s), measured on real pixels (PETS2009 S2L1, Farneback, GT boxes, 7 fps):
  # box-mean flow of a walking person median 0.35 h/s (p10-p90 0.25-0.57), standing 0.06; speed spread in
  # the box 0.14 walking, 0.05 standing. flow_mean 0.3 / flow_std 0.15 give walker-vs-stander pairs a median
  # synchrony of 0.13 and walker pairs ~0.7 (the reference's 0.5 / 0.3 in these units: 0.54 vs 0.78).
  # Aspect (h/w) and vertical dominance are unit-free ratios, so the reference's 1.0 and 2.0 keep their meaning.
  norms: {flow_mean: 0.3, flow_std: 0.15, aspect: 1.0, vertical_dominance: 2.0}
track:                      # track motion from box-centre histories (TrackHistory, pair_track_features)
  window_s: 1.0             # least-squares velocity over the last window_s seconds of each track. Chosen by
                            # leave-one-clip-out CV on CAVIAR (`pairint cv stage2`, features=motion, 3 seeds):
                            # pooled macro F1 0.25 s 82.5, 0.5 s 85.6, 1.0 s 86.8, 2.0 s 86.7
  max_samples: 64           # per-track ring buffer; samples closer than window_s / (max_samples - 1) are skipped
  max_tracks: 256           # more live tracks than this: the least recently seen is dropped
  forget_s: 2.0             # a track not seen for this long is forgotten
  min_samples: 3            # fewer samples in the window: velocity invalid
  min_span_s: 0.2           # ... or a shorter time span than this
  static_speed: 0.1         # h/s: slower counts as standing (heading alignment 0, speed ratio 1 when both)
  clamp: [-10.0, 10.0]
person_motion:              # per-person cues that see walking in every direction (pairint.features.person_motion),
                            # as symmetric pair terms (min, max, |diff|); with any motion (flow or track)
  enabled: auto             # auto: on where the data has frames, off from boxes alone (CAVIAR, docs/results.md); true | false
  window_s: 1.0             # least-squares slopes (ground speed, looming) and limb means over this window
  long_window_s: 2.0        # > 0: ground speed also over this longer window (box noise that wanders over ~1 s reads
                            # as a slow walk at a low camera's depths); 0: off. The demo's 6-fold cv, seeds 42 / 59,
                            # 0 -> 2: macro F1 78.5 / 77.6 -> 78.9 / 79.5, toward / away walking F1 0.621 / 0.627 ->
                            # 0.642 / 0.657 (docs/results.md, "The demo scenes"). The shipped box-track model has it too
  speed_error: snr          # columns of each ground speed's error, from the fit's residuals: far from a low camera,
                            # box noise moves the depth by metres, and its error says how far to trust the speed.
                            # snr (speed over its standard error) | se (the error, m/s) | none (older checkpoints).
                            # Demo 6-fold cv, seeds 42 / 59, none -> snr: toward / away walking F1 0.642 / 0.657 ->
                            # 0.681 / 0.702 (se: 0.657 / 0.650; docs/results.md, "The demo scenes"). The shipped model has snr
  snr_floor_mps: 0.1        # snr divides by at least this error: smooth boxes (interpolated ground truth, a filtering
                            # tracker) have ~0 error, and a still person's 0.05 m/s must not read as a walk there
                            # (with a 1 mm/s floor PETS 2009's ground-truth boxes read a median 8.8 for people slower
                            # than 0.2 m/s). Demo 6-fold cv, seed 42: toward / away 0.681 -> 0.677, within noise
  body_height_m: 1.7        # assumed body height for the ground plane (metres come out in its units)
  hfov_deg: 60.0            # focal-length prior of the ground plane (depth, hence speed toward the camera, scales with it)
  min_samples: 3            # fewer samples in the window (or a shorter span) -> the person's cues are 0
  min_span_s: 0.3
  max_speed_mps: 5.0        # ground speeds are capped here (a bad fit or an id switch)
  refit_s: 1.0              # the ground plane is refitted on the boxes about this often (scene time)
  forget_s: 2.0             # a track not seen for this long is forgotten
  period_s: [0.25, 0.75]    # limb periodicity: autocorrelation lags (a step takes ~0.5 s)
  torso_rows: [0.15, 0.5]   # box rows (0 head .. 1 feet) whose median flow is the box's own translation
  limb_scale: box           # the box's own scale change, removed from limb motion: box (box height / the track's
                            # previous one) | flow (the slope of the per-row median vertical flow over the box) | none.
                            # Box heights jitter ~3 % a frame: with box a standing person's lower-half limb motion on
                            # robot_mid reads a median 0.25 h/s, a walker's 0.27; flow separates them far better one
                            # cue at a time, yet the demo's 6-fold cv, seeds 42 / 59, gave toward / away walking F1
                            # 0.677 / 0.657 with box and 0.658 / 0.649 with flow (docs/results.md, "The demo scenes")
  stride: 2                 # limb motion reads every stride-th working pixel
  clamp: [-10.0, 10.0]
  ground_check: true        # a column saying whether the boxes follow the ground-plane law (not from a camera
                            # looking straight down), and ground speed 0 where they do not
  camera_check: false       # with ground_check, a column camera_still: 0 while the camera moves (the background's
                            # image motion, flow.camera_motion, read on every frame with images, has a median over
                            # window_s above still_camera_hps), else 1 (also without frames or a background model);
                            # ground speed from a moving camera is relative to it. Off: it cost 2-3 points (docs/results.md)
  still_camera_hps: 0.02    # image heights per second; on the demo scenes still cameras read <= 0.015, moving ones >= 0.04
  odometry: true            # where frames carry the camera's pose (Frame.ego_pose: a robot's odometry, the demo's
                            # odometry/<scene>.json), ground speed is over the ground, not relative to the moving camera
  intrinsics: false         # where frames carry the camera's focal length (Frame.focal_px: a calibrated camera, the
                            # demo's scene_info/<scene>.json; pipeline.focal_px for pairint infer), the ground plane
                            # uses it instead of the hfov_deg prior: depth scales with it, and a driving robot's
                            # odometry only cancels a standing person's apparent motion at the true scale
  pitch_jitter: false       # measure the camera's pitching from the boxes (each pair of persons' foot rows shifting
                            # together against the box-height law) and trust the foot rows that much less: depth from
                            # the foot row moves with the pitch of a robot rolling over uneven ground, box height not
  relative_aspect: false    # one more cue (3 pair columns): each person's box aspect log(h / w), over window_s, less
                            # the scene's upright people's (aspect_quantile of every whole box over aspect_memory_s
                            # seconds). A sitting person's box is squatter than the standing ones of the same camera,
                            # whatever the camera; motion alone cannot tell a still standing person from a sitting one
  aspect_memory_s: 30.0
  aspect_quantile: 0.8
