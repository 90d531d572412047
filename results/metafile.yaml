models:
- name: stage2-none-geometry
  config: conf/stage2.yaml backbone=none features.set=geometry data=demo
  params: 70019
  flops: 136960
  metrics:
    accuracy: 0.4826
    mpca: 0.529
    macro_f1: 0.5189
  split: demo:test
  mlflow_run: c5724747522a4a5d9bc82888688414a7
  command: pairint ablation data=demo
  fps: null
  notes: ''
  extra: {}
- name: stage2-none-motion
  config: conf/stage2.yaml backbone=none features.set=motion data=demo
  params: 70019
  flops: 136960
  metrics:
    accuracy: 0.5512
    mpca: 0.5098
    macro_f1: 0.5046
  split: demo:test
  mlflow_run: 6faca5f846fe4873b49444561f52bedb
  command: pairint ablation data=demo
  fps: null
  notes: ''
  extra: {}
- name: stage2-none-both
  config: conf/stage2.yaml backbone=none features.set=both data=demo
  params: 72579
  flops: 142080
  metrics:
    accuracy: 0.6681
    mpca: 0.6755
    macro_f1: 0.668
  split: demo:test
  mlflow_run: 1e1983dd1b9c4c28a267b969f43bb20f
  command: pairint ablation data=demo
  fps: null
  notes: ''
  extra: {}
- name: stage1-caviar
  config: runs/caviar/s1/config.yaml
  params: 874
  flops: 1600
  metrics:
    membership_accuracy: 0.9765
    pair_f1: 0.9058
    pair_precision: 0.8859
    pair_recall: 0.9265
    pair_ap: 0.8591
    group_f1: 0.9058
  split: caviar:val
  mlflow_run: 9f296e0335714ae6b13f93ba89f936ac
  command: pairint train stage1 data=caviar data.root=../shared/data/caviar out=runs/caviar/s1
  fps: null
  notes: ''
  extra:
    baselines:
      distance:
        membership_accuracy: 0.9607
        pair_f1: 0.8381
      logistic_regression:
        membership_accuracy: 0.9531
        pair_f1: 0.8183
      singletons:
        membership_accuracy: 0.878
        pair_f1: 0.0
- name: stage2-caviar-track
  config: runs/caviar/s2/config.yaml
  params: 71043
  flops: 139008
  metrics:
    accuracy: 0.95
    mpca: 0.9324
    macro_f1: 0.9247
  split: caviar:val
  mlflow_run: c9d51a2dfb6a475e9a26d4284fb6ea36
  command: pairint train stage2 data=caviar data.root=../shared/data/caviar features=motion
    stage1_checkpoint=runs/caviar/s1/best.ckpt out=runs/caviar/s2
  fps: null
  notes: ''
  extra:
    group_activity:
      accuracy_predicted_groups: 0.945
      accuracy_true_groups: 0.95
- name: stage1-demo
  config: runs/demo/stage1/config.yaml
  params: 874
  flops: 1600
  metrics:
    membership_accuracy: 0.9005
    pair_f1: 0.8579
    pair_precision: 0.9293
    pair_recall: 0.7967
    pair_ap: 0.9487
    group_f1: 0.9143
  split: demo:val
  mlflow_run: 8fde10a381264c52b3a6b29a48b4e0cd
  command: pairint train stage1 out=runs/demo/stage1
  fps: null
  notes: ''
  extra:
    baselines:
      distance:
        membership_accuracy: 0.5991
        pair_f1: 0.2068
      logistic_regression:
        membership_accuracy: 0.9123
        pair_f1: 0.7858
      singletons:
        membership_accuracy: 0.526
        pair_f1: 0.0
- name: stage2-demo-dis05
  config: runs/demo/stage2-dis05/eval/config.yaml
  params: 72579
  flops: 142080
  metrics:
    accuracy: 0.6579
    mpca: 0.6148
    macro_f1: 0.6276
  split: demo:test
  mlflow_run: a18b393ccb854229b119a321064c7ce6
  command: pairint train stage2 flow=dis flow.scale=0.5 out=runs/demo/stage2-dis05
    stage1_checkpoint=runs/demo/stage1/best.ckpt; pairint evaluate stage2 checkpoint=runs/demo/stage2-dis05/best.ckpt
  fps: null
  notes: ''
  extra:
    group_activity:
      accuracy_predicted_groups: 0.6625
      accuracy_true_groups: 0.6811
- name: stage2-efficientnet_lite0-both
  config: conf/stage2.yaml backbone=efficientnet_lite0 features.set=both data=demo
  params: 1907715
  flops: 1540221056
  metrics:
    accuracy: 0.7019
    mpca: 0.7016
    macro_f1: 0.7115
  split: demo:test
  mlflow_run: ccfc37f15e014f7ca07c8c8ae552b53c
  command: pairint ablation 'backbones=[efficientnet_lite0]' 'feature_sets=[both]'
    out=runs/demo/ablation-lite0-3seeds
  fps: null
  notes: mean over seeds 42/59/108; MLflow run of seed 42
  extra: {}
- name: stage2-caviar-none-motion-track-cv
  config: conf/cv.yaml data=caviar features.set=motion features.motion=track backbone=none
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.8794
    mpca: 0.875
    macro_f1: 0.8756
  split: caviar:leave-one-scene-out (8 folds, 3 seeds)
  mlflow_run: af717beb184e44d3ae3581e12cfa0dbe
  command: pairint cv stage2 data=caviar data.root=../shared/data/caviar 'cv.seeds=[42,59,108]' cv.refit=false features.person_motion.enabled=true
  fps: null
  notes: ''
  extra: {}
- name: stage2-efficientnet_lite0-none
  config: conf/stage2.yaml backbone=efficientnet_lite0 features.set=none data=demo
  params: 1774979
  flops: 1539956352
  metrics:
    accuracy: 0.5707
    mpca: 0.5368
    macro_f1: 0.5528
  split: demo:test
  mlflow_run: 19bca638fa40418b8561f69291382f4f
  command: pairint ablation 'backbones=[efficientnet_lite0]' 'feature_sets=[both]'
    out=runs/demo/ablation-lite0-3seeds
  fps: null
  notes: mean over seeds 42/59/108; MLflow run of seed 42
  extra: {}
- name: stage1-scale_free-demo-to-demo
  config: runs/transfer/demo/config.yaml
  params: 82
  flops: 162
  metrics:
    pair_precision: 0.8268
    pair_recall: 0.6207
    pair_f1: 0.7091
    pair_ap: 0.8322
    membership_accuracy: 0.7997
    group_f1: 0.8146
    calibration_error: 0.0111
  split: demo:test
  mlflow_run: acf53184f77d4f2b8266148c3f721c01
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-demo-to-caviar
  config: runs/transfer/demo/config.yaml
  params: 82
  flops: 162
  metrics:
    pair_precision: 0.8824
    pair_recall: 0.631
    pair_f1: 0.7358
    pair_ap: 0.8665
    membership_accuracy: 0.9338
    group_f1: 0.7358
    calibration_error: 0.0466
  split: caviar:all
  mlflow_run: acf53184f77d4f2b8266148c3f721c01
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-caviar-to-demo
  config: runs/transfer/caviar/config.yaml
  params: 82
  flops: 162
  metrics:
    pair_precision: 0.414
    pair_recall: 0.9469
    pair_f1: 0.5761
    pair_ap: 0.6547
    membership_accuracy: 0.4937
    group_f1: 0.4783
    calibration_error: 0.1671
  split: demo:all
  mlflow_run: 4e901cd9341442a9819b5af585c80a50
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-caviar-to-caviar
  config: runs/transfer/caviar/config.yaml
  params: 82
  flops: 162
  metrics:
    pair_precision: 0.861
    pair_recall: 0.8905
    pair_f1: 0.8755
    pair_ap: 0.9465
    membership_accuracy: 0.9691
    group_f1: 0.8755
    calibration_error: 0.0094
  split: caviar:val
  mlflow_run: 4e901cd9341442a9819b5af585c80a50
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-mix-to-demo
  config: runs/transfer/mix/config.yaml
  params: 82
  flops: 162
  metrics:
    pair_precision: 0.7994
    pair_recall: 0.6664
    pair_f1: 0.7269
    pair_ap: 0.8148
    membership_accuracy: 0.8129
    group_f1: 0.8378
    calibration_error: 0.0109
  split: demo:all
  mlflow_run: baa1e0292a824e26981e524282738d2d
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-mix-to-caviar
  config: runs/transfer/mix/config.yaml
  params: 82
  flops: 162
  metrics:
    pair_precision: 0.9075
    pair_recall: 0.7513
    pair_f1: 0.822
    pair_ap: 0.9291
    membership_accuracy: 0.9525
    group_f1: 0.8231
    calibration_error: 0.0219
  split: caviar:all
  mlflow_run: baa1e0292a824e26981e524282738d2d
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-demo-to-demo
  config: /work/exp/s16/transfer2_drop_inf/demo/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.5477
    mpca: 0.538
    macro_f1: 0.5284
  split: demo:test
  mlflow_run: a64b08b79d2c46889936ed228a6a68ae
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-demo-to-caviar
  config: /work/exp/s16/transfer2_drop_inf/demo/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.8351
    mpca: 0.5474
    macro_f1: 0.5625
  split: caviar:all
  mlflow_run: a64b08b79d2c46889936ed228a6a68ae
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-caviar-to-demo
  config: /work/exp/s16/transfer2_drop_inf/caviar/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.5927
    mpca: 0.4897
    macro_f1: 0.4358
  split: demo:all
  mlflow_run: 6f715c3ebe58410aa3d7b80ac1308f1b
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-caviar-to-caviar
  config: /work/exp/s16/transfer2_drop_inf/caviar/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.9625
    mpca: 0.9674
    macro_f1: 0.9451
  split: caviar:val
  mlflow_run: 6f715c3ebe58410aa3d7b80ac1308f1b
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-mix-to-demo
  config: /work/exp/s16/transfer2_drop_inf/mix/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.6148
    mpca: 0.6167
    macro_f1: 0.6019
  split: demo:all
  mlflow_run: 44d1b9324c2642998570bddf55aa7ade
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-mix-to-caviar
  config: /work/exp/s16/transfer2_drop_inf/mix/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.8866
    mpca: 0.589
    macro_f1: 0.5929
  split: caviar:all
  mlflow_run: 44d1b9324c2642998570bddf55aa7ade
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
