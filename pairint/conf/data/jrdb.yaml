# JRDB social labels (JRDB-Act / JRDB-Social), stitched 360-degree panoramas.
name: jrdb
reader: jrdb
root: data/jrdb
obtain: "register at jrdb.erc.monash.edu, download the 2D social labels and stitched images; see README"
labels_dir: labels/labels_2d_activity_social_stitched
images_dir: images/image_stitched
image_width: 3760
image_height: 480
has_frames: true   # frames (images or video) come with the boxes: optical flow is possible
panoramic: true
odometry_dir: null       # a folder of <scene>.json camera poses per frame ({"frames": {stem: [x, y, yaw]}},
                         # REP 103), if you export the robot's odometry
fps: 15.0
frame_step: 1            # keep every n-th annotated frame
filters:
  occlusion: false       # keep only Fully_visible / Mostly_visible persons' pairs
  visible: [Fully_visible, Mostly_visible]
  edge: false            # drop persons whose box is within edge_margin px of the panorama's left/right border
  edge_margin: 200
invalid: error       # a record breaking the input contract (bad or far-off box, repeated id, time not
                     # increasing): error (a DataError naming file and record) | skip (left out,
                     # counted, one warning per reason); skip_bad_boxes: true is the older spelling of skip
box_margin: 1.0      # boxes must lie inside the frame grown by this many frame sizes on every side
splits:
  train: [bytes-cafe-2019-02-07_0, clark-center-2019-02-28_1, cubberly-auditorium-2019-04-22_0, discovery-walk-2019-02-28_1, food-trucks-2019-02-12_0, forbes-cafe-2019-01-22_0, gates-159-group-meeting-2019-04-03_0, gates-to-clark-2019-02-28_1, gates-ai-lab-2019-04-17_0, gates-basement-elevators-2019-01-17_1, hewlett-class-2019-01-23_0, hewlett-packard-intersection-2019-01-24_0, huang-2-2019-01-25_0, huang-2-2019-01-25_1, huang-basement-2019-01-25_0, huang-intersection-2019-01-22_0, indoor-coupa-cafe-2019-02-06_0, lomita-serra-intersection-2019-01-30_0, memorial-court-2019-03-16_0, meyer-green-2019-03-16_1, nvidia-aud-2019-04-18_0, nvidia-aud-2019-01-25_0, outdoor-coupa-cafe-2019-02-06_0, quarry-road-2019-02-28_0, serra-street-2019-01-30_0, stlc-111-2019-04-19_0, packard-poster-session-2019-03-20_2, svl-meeting-gates-2-2019-04-08_1, tressider-2019-03-16_2, tressider-2019-04-26_1, tressider-2019-04-26_2]
  val: [clark-center-2019-02-28_0, discovery-walk-2019-02-28_0, gates-ai-lab-2019-02-08_0, gates-foyer-2019-01-17_0, hewlett-class-2019-01-23_1, jordan-hall-2019-04-22_0, nvidia-aud-2019-04-18_1, packard-poster-session-2019-03-20_1, stlc-111-2019-04-19_1, svl-meeting-gates-2-2019-04-08_0, tressider-2019-03-16_1, tressider-2019-04-26_3]
  test: [clark-center-intersection-2019-02-28_0, cubberly-auditorium-2019-04-22_1, gates-basement-elevators-2019-01-17_0, gates-to-clark-2019-02-28_0, meyer-green-2019-03-16_0, nvidia-aud-2019-04-18_2, packard-poster-session-2019-03-20_0, stlc-111-2019-04-19_2, tressider-2019-03-16_0, tressider-2019-04-26_0]
split: test              # the split `pairint evaluate` scores
stage1_train_scenes: null   # Stage 1 trains on the first N train scenes (null: all of them; see conf/data/demo.yaml)
