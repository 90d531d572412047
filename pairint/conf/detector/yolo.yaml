# A YOLO person detector exported to ONNX, run with OpenCV's DNN module (pairint.perception.detectors.OnnxYoloDetector).
# The weights are yours (nothing is downloaded): `pairint infer ... detector=yolo detector.weights=yolov8n.onnx`.
name: yolo
kind: onnx
weights: null           # path to the .onnx file (e.g. exported with `yolo export model=yolov8n.pt format=onnx`)
layout: yolov8          # yolov8: (1, 4+C, K) outputs (v8 / v11) | yolov5: (1, K, 5+C) with objectness
input_size: 640         # square network input; frames are letterboxed into it
person_class: 0         # COCO class index of "person"
min_score: 0.35
nms_threshold: 0.45
