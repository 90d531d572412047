# Zero-shot inference: `pairint infer input=VIDEO_OR_FRAMES_DIR [boxes=MOT_OR_CVML_FILE] [detector=hog|yolo]
#                      out=DIR [stage1=CKPT stage2=CKPT] [fps=N] [max_frames=N] [flow=farneback flow.scale=1]`
# Outputs in out/: annotated.mp4 (mp4v), frames.jsonl (one record per frame), summary.json; with offline.enabled also
# frames.offline.jsonl and annotated.offline.mp4 (recorded video: decisions over centred windows).
defaults:
  - _self_
  - detector: null          # detector=hog (OpenCV HOG, offline) | yolo (your ONNX weights); overrides boxes=
  - flow: dis               # the fast path by default: DIS at scale 0.5 replaces the checkpoint's flow backend
                            # (flow=farneback flow.scale=1: the paper's setting; ~flow: the checkpoint's own)

input: null                 # a video file or a folder of numbered images
boxes: null                 # person boxes with track ids: CVML .xml or MOT .txt (frame,id,x,y,w,h,...)
odometry: null              # a robot's camera poses: {"frames": {"<0-based frame position>": [x, y, yaw]}} (REP 103:
                            # metres, x forward, y left, yaw counter-clockwise); every processed frame needs one.
                            # null: the camera is taken to stand still
boxes_min_confidence: null  # MOT rows with a lower conf are dropped (a det.txt's detector threshold); null:
                            # conf/data/mot.yaml's min_confidence
out: runs/infer
stage1: pretrained   # a best.ckpt, or `pretrained`: the model shipped in the package (MODEL_CARD.md)
stage2: pretrained   # likewise; null: Stage 1 and groups only, no interaction types
fps: null                   # null: from the box file's data config (PETS 2009: 7), else the video header
start_frame: 0              # first frame position to process (0-based)
max_frames: null            # stop after this many frames
track: auto                 # auto: track only boxes without ids (detector output) | always: re-track file boxes too
write_video: true
offline:                    # recorded video: also write frames.offline.jsonl (and annotated.offline.mp4 with write_video),
                            # every frame decided again over a centred window (future frames used, so never a robot's
                            # stream), as evaluation's offline_centered
  enabled: false            # true: after the run, also decide every frame over centred windows (recorded video only)
  window_s: null            # Stage 1's centred window; null: the Stage 1 checkpoint's (temporal.offline_window_s)
  threshold: null           # null: the threshold chosen on val for that window, stored in the checkpoint
  type_window_s: null       # the Stage 2 types' centred window; null: the Stage 2 checkpoint's temporal.offline_window_s
video_segment_frames: 150   # the video is written as out/annotated.segments/annotated-NNN.mp4 of this many frames,
                            # each closed when full (a killed run keeps them, readable), joined into annotated.mp4
                            # at the end; SIGINT / SIGTERM stop after the current frame and write summary.json
progress: true              # a progress bar on a terminal; in CI or a log, a line every 5 s

threads:                    # pinned for the run (torch.set_num_threads, cv2.setNumThreads)
  torch: 1                  # the Stage 1 / 2 networks are tiny: a second intra-op thread only adds wake-up
                            # latency (24 ms vs 0.1 ms per call measured on a busy 2-core machine)
  cv2: 2                    # dense flow and HOG do use both cores

# How a box file is read: by suffix, the reader and the conf/data/<data>.yaml whose settings it takes;
# first_frame is the file's number of video frame 0 (CVML counts from 0, MOT from 1).
box_formats:
  xml: {reader: cvml, data: pets2009, first_frame: 0}
  txt: {reader: mot, data: mot, first_frame: 1}

# Keys merged over the Stage 2 checkpoint's flow config (conf/flow/dis.yaml by default, above); null keeps the
# trained value. The flow's direction is always the checkpoint's (what its motion statistics were learned on):
# conf/flow's is not used, and flow.direction=... is refused.
flow:
  scale: null

pipeline:                   # pairint.inference.pipeline.Pipeline settings (also Pipeline.from_checkpoints(**overrides))
  threshold: null           # Stage 1 probability for "together"; null: the checkpoint's (chosen on val)
  smoothing_s: null         # causal mean of a pair's Stage 1 probability over its last seconds (0: off); null: the
                            # checkpoint's window (temporal.window_s), with the threshold chosen on val for it
  type_smoothing_s: null    # the same for Stage 2 type probabilities; null: the Stage 2 checkpoint's window
  min_group_size: 2         # groups smaller than this are not reported (>= 2)
  type_every_pair: false    # Stage 2 also scores the pairs Stage 1 keeps apart (PairResult.frame_type_probabilities,
                            # what the offline pass types from; offline.enabled turns it on); the streaming output
                            # is the same either way
  invalid: error            # a bad box, frame time or ego pose given to step(), or a bad row of boxes= / odometry=:
                            # error (a DataError naming frame and box) | skip (left out, counted by reason in
                            # summary.json "skipped" or, for the files, in one warning per reason; a non-finite ego
                            # pose is taken as unknown)
  box_margin: 1.0           # boxes must lie inside the frame grown by this many frame sizes per side
  restart_after_s: 1.0      # with invalid=skip: a frame time this far or more before the previous frame's (a replayed
                            # log, a clock reset) starts a new sequence (reset, warned) instead of every later frame
                            # being skipped as not after the previous one; null: never
  group_memory_s: 0.5       # a vanished group keeps its id this many seconds (for short drop-outs; seconds, not
                            # frames, so the setting holds at any frame rate)
  panoramic: false          # 360-degree panorama (wrap-around distances)
  image_width: null         # null: the frame's own size
  image_height: null
  focal_px: null            # the camera's focal length in pixels (its intrinsics), read by Stage 2 models trained with
                            # features.person_motion.intrinsics; null: their field-of-view prior (hfov_deg)
  fps: null                 # the API's: step(time=None) takes time = frame count / fps; null: the wall clock.
                            # pairint infer refuses it (it times each frame by its position and fps=)
  backbone: {}              # keys merged over the Stage 2 checkpoint's backbone config (e.g. weights: PATH)
  tracker:                  # pairint.perception.iou_tracker.IouTracker, for boxes without ids
    min_iou: 0.2            # predicted box vs detection IoU needed to continue a track
    confirm_hits: 3         # a track is reported after this many consecutive matched frames
    max_coast_s: 0.5        # a confirmed track unmatched for longer than this many seconds is deleted
    velocity_smoothing_s: 0.15  # time constant of the velocity's running average (constant-velocity model): a
                            # measurement dt s after the last weighs 1 - exp(-dt / this); 0.15 s gives the newest
                            # half the weight at 10 fps, a fifth at 30
    max_tracks: 256
    max_center_jump: 0.5    # or a detection centre within this many box heights of the predicted centre (0: IoU only)

viz:                        # pairint.inference.viz.FrameDrawer (BGR colours)
  colors:
    walking: [0, 165, 255]  # orange
    standing: [255, 160, 0] # blue
    sitting: [80, 200, 60]  # green
  untyped_color: [255, 0, 255]   # magenta: together, Stage 2 type not known yet
  person_color: [255, 255, 255]
  thickness: 2
  font_scale: 0.45
  group_padding: 0.08       # group outline margin around member boxes, fraction of box size
  type_hold_frames: 4       # a type is shown once it has held this many frames in a row (1: every frame's own)
  contact_sheet: 8          # frames sampled into out/contact_sheet.png for a quick look (0: none)
  legend: true
