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
  notes: an earlier demo generator and code; not re-run, the ablation takes hours
    here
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
  notes: an earlier demo generator and code; not re-run, the ablation takes hours
    here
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
  notes: an earlier demo generator and code; not re-run, the ablation takes hours
    here
  extra: {}
- name: stage1-caviar
  config: runs/caviar/s1/config.yaml
  params: 46
  flops: 90
  metrics:
    membership_accuracy: 0.9715
    pair_f1: 0.8762
    pair_precision: 0.9319
    pair_recall: 0.8268
    pair_ap: 0.9531
    group_f1: 0.8762
  split: caviar:val
  mlflow_run: bee6d5d0c2d745c69e8ae7ee10a5e9cc
  command: pairint train stage1 data=caviar data.root=../shared/data/caviar out=runs/caviar/s1
  fps: null
  notes: ''
  extra:
    baselines:
      distance:
        membership_accuracy: 0.868
        pair_f1: 0.0668
      logistic_regression:
        membership_accuracy: 0.9591
        pair_f1: 0.8475
      singletons:
        membership_accuracy: 0.878
        pair_f1: 0.0
- name: stage2-caviar-track
  config: runs/caviar/s2/config.yaml
  params: 71043
  flops: 139008
  metrics:
    accuracy: 0.93
    mpca: 0.8926
    macro_f1: 0.8926
  split: caviar:val
  mlflow_run: 1bb161589dfd47ca9c666d82c06e3c7e
  command: pairint train stage2 data=caviar data.root=../shared/data/caviar features=motion
    stage1_checkpoint=runs/caviar/s1/best.ckpt out=runs/caviar/s2
  fps: null
  notes: ''
  extra:
    group_activity:
      accuracy_predicted_groups: 0.875
      accuracy_true_groups: 0.95
- name: stage1-demo
  config: runs/demo/stage1/config.yaml
  params: 46
  flops: 90
  metrics:
    membership_accuracy: 0.8178
    pair_f1: 0.7587
    pair_precision: 0.7945
    pair_recall: 0.726
    pair_ap: 0.8338
    group_f1: 0.8147
  split: demo:val
  mlflow_run: bc6e12b4558d4235917cda0ef5e7f884
  command: make train (pairint train stage1 data=demo out=runs/demo/stage1)
  fps: null
  notes: ''
  extra:
    baselines:
      distance:
        membership_accuracy: 0.4268
        pair_f1: 0.0948
      logistic_regression:
        membership_accuracy: 0.7594
        pair_f1: 0.6171
      singletons:
        membership_accuracy: 0.4112
        pair_f1: 0.0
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
  notes: mean over seeds 42/59/108; MLflow run of seed 42; an earlier demo generator
    and code; not re-run, the ablation takes hours here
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
  notes: mean over seeds 42/59/108; MLflow run of seed 42; an earlier demo generator
    and code; not re-run, the ablation takes hours here
  extra: {}
- name: stage1-scale_free-demo-to-demo
  config: runs/transfer/demo/config.yaml
  params: 46
  flops: 90
  metrics:
    pair_precision: 0.8143
    pair_recall: 0.7498
    pair_f1: 0.7807
    pair_ap: 0.8526
    membership_accuracy: 0.8111
    group_f1: 0.8485
    calibration_error: 0.0114
  split: demo:test
  mlflow_run: 1913524ddd36476ca793260c94f04e4d
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-demo-to-caviar
  config: runs/transfer/demo/config.yaml
  params: 46
  flops: 90
  metrics:
    pair_precision: 0.8267
    pair_recall: 0.7232
    pair_f1: 0.7715
    pair_ap: 0.8758
    membership_accuracy: 0.9375
    group_f1: 0.7731
    calibration_error: 0.0521
  split: caviar:all
  mlflow_run: 1913524ddd36476ca793260c94f04e4d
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
    pair_recall: 0.8286
    pair_f1: 0.6618
    pair_ap: 0.6888
    membership_accuracy: 0.6219
    group_f1: 0.6488
    calibration_error: 0.1267
  split: demo:all
  mlflow_run: c89dda3f4d4e40fc81a64e0886b309d8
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
  mlflow_run: c89dda3f4d4e40fc81a64e0886b309d8
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-mix-to-demo
  config: runs/transfer/mix/config.yaml
  params: 46
  flops: 90
  metrics:
    pair_precision: 0.787
    pair_recall: 0.7
    pair_f1: 0.741
    pair_ap: 0.8158
    membership_accuracy: 0.8154
    group_f1: 0.8613
    calibration_error: 0.0121
  split: demo:all
  mlflow_run: d6da53ee41e34a6abdfd2336ffa01cab
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-mix-to-caviar
  config: runs/transfer/mix/config.yaml
  params: 46
  flops: 90
  metrics:
    pair_precision: 0.8859
    pair_recall: 0.7841
    pair_f1: 0.8319
    pair_ap: 0.9185
    membership_accuracy: 0.9537
    group_f1: 0.8333
    calibration_error: 0.02
  split: caviar:all
  mlflow_run: d6da53ee41e34a6abdfd2336ffa01cab
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-demo-to-demo
  config: runs/transfer-stage2/demo/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.5757
    mpca: 0.5296
    macro_f1: 0.5282
  split: demo:test
  mlflow_run: 62f5c7e541d74c94bf9f41c24e55c0fe
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-demo-to-caviar
  config: runs/transfer-stage2/demo/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.8273
    mpca: 0.5357
    macro_f1: 0.5487
  split: caviar:all
  mlflow_run: 62f5c7e541d74c94bf9f41c24e55c0fe
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-caviar-to-demo
  config: runs/transfer-stage2/caviar/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.5429
    mpca: 0.4751
    macro_f1: 0.4104
  split: demo:all
  mlflow_run: cb5e6ad7c347459fa5765693d0e669b4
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
  mlflow_run: cb5e6ad7c347459fa5765693d0e669b4
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-mix-to-demo
  config: runs/transfer-stage2/mix/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.633
    mpca: 0.6116
    macro_f1: 0.6034
  split: demo:all
  mlflow_run: acb1c564fe7747e1acd6fcb65d28fbf7
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-mix-to-caviar
  config: runs/transfer-stage2/mix/config.yaml
  params: 76163
  flops: 149248
  metrics:
    accuracy: 0.744
    mpca: 0.4672
    macro_f1: 0.4938
  split: caviar:all
  mlflow_run: acb1c564fe7747e1acd6fcb65d28fbf7
  command: pairint transfer stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-demo
  config: runs/demo/stage2/eval/config.yaml
  params: 81795
  flops: 160512
  metrics:
    accuracy: 0.7317
    mpca: 0.7466
    macro_f1: 0.7295
  split: demo:test
  mlflow_run: 3166f0fe273e43c8abf94a82e3b87fe5
  command: make train; pairint evaluate stage2 checkpoint=runs/demo/stage2/best.ckpt
    data.split=test out=runs/demo/stage2/eval
  fps: null
  notes: ''
  extra:
    group_activity:
      accuracy_predicted_groups: 0.6195
      accuracy_true_groups: 0.766
