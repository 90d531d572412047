# Your own detections / tracks in MOT format (frame,id,x,y,w,h,conf,...; frames 1-based) with a video
# or a folder of frames. root holds <scene>.txt plus <scene>.mp4|.avi or <scene>/ frames.
name: mot
reader: mot
root: data/mot
obtain: "write your tracker's output in MOTChallenge format"
image_width: null           # read from the video / first frame when null
image_height: null
has_frames: true   # frames (images or video) come with the boxes: optical flow is possible
panoramic: false
fps: null                   # read from the video when null
files: "{scene}.txt"         # one track file per scene, under root
min_confidence: 0.0         # rows with conf below this are dropped (rows without conf are kept)
untracked_ids: error         # a negative id (MOTChallenge det.txt writes -1 for untracked detections): error |
                            # detections (each row its own box, numbered -1, -2, ... in its frame; `pairint infer
                            # boxes=det.txt` then tracks them)
skip_bad_boxes: false       # true: a zero/negative-size or non-finite box is a counted, logged skip; false: an error
video: ["{scene}.mp4", "{scene}.avi"]   # tried in order; else frames_dir
frames_dir: "{scene}"
labelled: false
splits: {}
split: all
