# ETH (seq_eth, seq_hotel) and UCY (students03, zara01, zara02) pedestrian trajectories in metres with
# scene-level group labels; no boxes and no frames: for ground-position Stage 1 only. See README (Datasets).
name: eth_ucy
reader: eth_ucy
root: ../shared/data/eth_ucy
obtain: "obsmat.txt + groups.txt per scene folder from the OpenTraj collection (github crowdbotp/OpenTraj, datasets/ETH and datasets/UCY)"
image_width: null          # no images
image_height: null
has_frames: false
panoramic: false
fps: 2.5                    # annotation rate: one row per person every 0.4 s
# obsmat frame numbers count video frames: seq_eth steps by 6 per 0.4 s (15 per second), the others by 10 (25)
frame_numbers_per_second: {seq_eth: 15.0, default: 25.0}
frame_step: 1               # keep every n-th annotated frame (rows 0.4 s apart)
group_type: null            # the labels mark walking together; null keeps them untyped positives for Stage 1
labelled: true
# T-DANTE / DANTE time split: N cuts each scene into N contiguous time blocks named SCENE/block0 .. blockN-1
# (equal counts of frames with >= 2 persons; scripts/eth_ucy_time_split.py runs it); null: whole scenes
time_blocks: null
# Leave-one-scene-out: each fold holds one scene out (scripts/eth_ucy_groups.py runs all five). The named
# splits below are the fold that holds out zara01 for test, with hotel as validation.
scenes: [seq_eth, seq_hotel, students03, zara01, zara02]
splits:
  train: [seq_eth, students03, zara02]
  val: [seq_hotel]
  test: [zara01]
split: test
stage1_train_scenes: null   # Stage 1 trains on the first N train scenes (null: all of them; see conf/data/demo.yaml)
