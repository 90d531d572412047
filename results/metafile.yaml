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
  command: pairint cv stage2 data=caviar data.root=../shared/data/caviar 'cv.seeds=[42,59,108]'
    cv.refit=false features.person_motion.enabled=true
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
  params: 46
  flops: 90
  metrics:
    pair_precision: 0.8127
    pair_recall: 0.7402
    pair_f1: 0.7747
    pair_ap: 0.8481
    membership_accuracy: 0.8067
    group_f1: 0.8471
    calibration_error: 0.0113
  split: demo:test
  mlflow_run: cda7cd292bec48aca1cfc9989dcbfe76
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-demo-to-caviar
  config: runs/transfer/demo/config.yaml
  params: 46
  flops: 90
  metrics:
    pair_precision: 0.8269
    pair_recall: 0.726
    pair_f1: 0.7732
    pair_ap: 0.8735
    membership_accuracy: 0.9378
    group_f1: 0.7747
    calibration_error: 0.0527
  split: caviar:all
  mlflow_run: cda7cd292bec48aca1cfc9989dcbfe76
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-caviar-to-demo
  config: runs/transfer/caviar/config.yaml
  params: 46
  flops: 90
  metrics:
    pair_precision: 0.5508
    pair_recall: 0.8281
    pair_f1: 0.6616
    pair_ap: 0.6884
    membership_accuracy: 0.622
    group_f1: 0.6483
    calibration_error: 0.1265
  split: demo:all
  mlflow_run: 84068a76682b4c7bacdb5bf625e26249
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-caviar-to-caviar
  config: runs/transfer/caviar/config.yaml
  params: 46
  flops: 90
  metrics:
    pair_precision: 0.9319
    pair_recall: 0.8268
    pair_f1: 0.8762
    pair_ap: 0.9531
    membership_accuracy: 0.9715
    group_f1: 0.8762
    calibration_error: 0.0133
  split: caviar:val
  mlflow_run: 84068a76682b4c7bacdb5bf625e26249
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-mix-to-demo
  config: runs/transfer/mix/config.yaml
  params: 46
  flops: 90
  metrics:
    pair_precision: 0.7885
    pair_recall: 0.7113
    pair_f1: 0.7479
    pair_ap: 0.8183
    membership_accuracy: 0.8162
    group_f1: 0.8645
    calibration_error: 0.0107
  split: demo:all
  mlflow_run: 6d7cb6b107814eb0a1dcc26d8d832bac
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-mix-to-caviar
  config: runs/transfer/mix/config.yaml
  params: 46
  flops: 90
  metrics:
    pair_precision: 0.9088
    pair_recall: 0.7844
    pair_f1: 0.8421
    pair_ap: 0.9223
    membership_accuracy: 0.957
    group_f1: 0.8436
    calibration_error: 0.0217
  split: caviar:all
  mlflow_run: 6d7cb6b107814eb0a1dcc26d8d832bac
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-demo-to-demo
  config: runs/transfer-stage2/demo/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.5955
    mpca: 0.5455
    macro_f1: 0.5373
  split: demo:test
  mlflow_run: 4323b1c8aa224546b4f3a9925eaf29b3
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-demo-to-caviar
  config: runs/transfer-stage2/demo/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.8378
    mpca: 0.5461
    macro_f1: 0.5548
  split: caviar:all
  mlflow_run: 4323b1c8aa224546b4f3a9925eaf29b3
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-caviar-to-demo
  config: runs/transfer-stage2/caviar/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.5426
    mpca: 0.4749
    macro_f1: 0.4102
  split: demo:all
  mlflow_run: 0b48a865accc4976882e1b3c5d49349b
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-caviar-to-caviar
  config: runs/transfer-stage2/caviar/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.9375
    mpca: 0.9154
    macro_f1: 0.9062
  split: caviar:val
  mlflow_run: 0b48a865accc4976882e1b3c5d49349b
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-mix-to-demo
  config: runs/transfer-stage2/mix/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.6135
    mpca: 0.6001
    macro_f1: 0.5793
  split: demo:all
  mlflow_run: 9df3d212c1e843aca9ac9f75cc571fb7
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-mix-to-caviar
  config: runs/transfer-stage2/mix/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.8606
    mpca: 0.8465
    macro_f1: 0.853
  split: caviar:all
  mlflow_run: 9df3d212c1e843aca9ac9f75cc571fb7
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
