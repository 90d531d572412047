# Collective Activity Dataset frames with social-CAD group/activity annotations.
name: cad
reader: social_cad
root: data/cad
obtain: "CAD ActivityDataset (seqNN/frameNNNN.jpg) plus the social-CAD annotation files in social_CAD/; see README"
annotations_dir: social_CAD       # <N>_annotations.txt (N the sequence number, also 0N_ / seq0N_)
frames: "seq{seq:02d}/frame{frame:04d}.jpg"   # frame image path under root
image_width: 720
image_height: 480
has_frames: true   # frames (images or video) come with the boxes: optical flow is possible
panoramic: false
fps: 30.0
frame_step: 1               # keep every n-th annotated frame
no_group_id: null           # a social_group_id that marks a person alone (null: every id is a group)
invalid: error       # a record breaking the input contract (bad or far-off box, repeated id, time not
                     # increasing): error (a DataError naming file and record) | skip (left out,
                     # counted, one warning per reason); skip_bad_boxes: true is the older spelling of skip
box_margin: 1.0      # boxes must lie inside the frame grown by this many frame sizes on every side
# social_activity_id -> pairint type: 1 Crossing, 4 Walking -> walking; 2 Waiting, 3 Queuing, 5 Talking -> standing;
# 0 NA -> positive without a type.
activity_types: {0: null, 1: walking, 2: standing, 3: standing, 4: walking, 5: standing}
splits:
  train: [30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44]
  val: [1, 2, 3, 4, 12, 13, 14, 17, 18, 19, 20, 21, 22, 23, 24, 26]
  test: [5, 6, 7, 8, 9, 10, 11, 15, 16, 25, 28, 29]
split: test
stage1_train_scenes: null   # Stage 1 trains on the first N train scenes (null: all of them; see conf/data/demo.yaml)
