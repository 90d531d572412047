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
  params: 71043
  flops: 139008
  metrics:
    accuracy: 0.8709
    mpca: 0.8705
    macro_f1: 0.8678
  split: caviar:leave-one-scene-out (8 folds, 3 seeds)
  mlflow_run: 5c68b1d893c54867ae64784b88142456
  command: pairint cv stage2 data=caviar data.root=../shared/data/caviar features=motion
    cv.seeds=[42,59,108] out=runs/caviar/cv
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
    pair_precision: 0.8075
    pair_recall: 0.7157
    pair_f1: 0.7588
    pair_ap: 0.8325
    membership_accuracy: 0.8035
    group_f1: 0.8354
    calibration_error: 0.0111
  split: demo:test
  mlflow_run: 1be6b877b9fe461487c695ac634bea64
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-demo-to-caviar
  config: runs/transfer/demo/config.yaml
  params: 82
  flops: 162
  metrics:
    pair_precision: 0.8368
    pair_recall: 0.6834
    pair_f1: 0.7524
    pair_ap: 0.8624
    membership_accuracy: 0.9343
    group_f1: 0.7524
    calibration_error: 0.0525
  split: caviar:all
  mlflow_run: 1be6b877b9fe461487c695ac634bea64
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-caviar-to-demo
  config: runs/transfer/caviar/config.yaml
  params: 82
  flops: 162
  metrics:
    pair_precision: 0.4197
    pair_recall: 0.9465
    pair_f1: 0.5816
    pair_ap: 0.6609
    membership_accuracy: 0.4945
    group_f1: 0.4813
    calibration_error: 0.1638
  split: demo:all
  mlflow_run: 2e26502eb5ca432da73167c67861c7f6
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
  mlflow_run: 2e26502eb5ca432da73167c67861c7f6
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-mix-to-demo
  config: runs/transfer/mix/config.yaml
  params: 82
  flops: 162
  metrics:
    pair_precision: 0.8031
    pair_recall: 0.6676
    pair_f1: 0.7291
    pair_ap: 0.8142
    membership_accuracy: 0.8119
    group_f1: 0.8359
    calibration_error: 0.0105
  split: demo:all
  mlflow_run: d2fad4f9127546aa8734c79acb17f51c
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-mix-to-caviar
  config: runs/transfer/mix/config.yaml
  params: 82
  flops: 162
  metrics:
    pair_precision: 0.8983
    pair_recall: 0.7585
    pair_f1: 0.8225
    pair_ap: 0.9296
    membership_accuracy: 0.9522
    group_f1: 0.8253
    calibration_error: 0.0209
  split: caviar:all
  mlflow_run: d2fad4f9127546aa8734c79acb17f51c
  command: pairint transfer stage1
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-demo-to-demo
  config: runs/transfer-stage2/demo/config.yaml
  params: 75651
  flops: 148224
  metrics:
    accuracy: 0.5343
    mpca: 0.4867
    macro_f1: 0.4848
  split: demo:test
  mlflow_run: 9d8f7c0ad37a4144a5a2028c09ad3445
  command: pairint transfer stage2 fit.batch_size=1024 trainer.max_epochs=12 callbacks.early_stopping.patience=4
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-demo-to-caviar
  config: runs/transfer-stage2/demo/config.yaml
  params: 75651
  flops: 148224
  metrics:
    accuracy: 0.7749
    mpca: 0.5005
    macro_f1: 0.5245
  split: caviar:all
  mlflow_run: 9d8f7c0ad37a4144a5a2028c09ad3445
  command: pairint transfer stage2 fit.batch_size=1024 trainer.max_epochs=12 callbacks.early_stopping.patience=4
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-caviar-to-demo
  config: runs/transfer-stage2/caviar/config.yaml
  params: 75651
  flops: 148224
  metrics:
    accuracy: 0.5868
    mpca: 0.4804
    macro_f1: 0.4299
  split: demo:all
  mlflow_run: 7aa91daff4f44727a165be9c4242feb7
  command: pairint transfer stage2 fit.batch_size=1024 trainer.max_epochs=12 callbacks.early_stopping.patience=4
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-caviar-to-caviar
  config: runs/transfer-stage2/caviar/config.yaml
  params: 75651
  flops: 148224
  metrics:
    accuracy: 0.725
    mpca: 0.827
    macro_f1: 0.6947
  split: caviar:val
  mlflow_run: 7aa91daff4f44727a165be9c4242feb7
  command: pairint transfer stage2 fit.batch_size=1024 trainer.max_epochs=12 callbacks.early_stopping.patience=4
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-mix-to-demo
  config: runs/transfer-stage2/mix/config.yaml
  params: 75651
  flops: 148224
  metrics:
    accuracy: 0.5756
    mpca: 0.5842
    macro_f1: 0.5687
  split: demo:all
  mlflow_run: e465ae8db2ac4050ba49353af93723ed
  command: pairint transfer stage2 fit.batch_size=1024 trainer.max_epochs=12 callbacks.early_stopping.patience=4
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-mix-to-caviar
  config: runs/transfer-stage2/mix/config.yaml
  params: 75651
  flops: 148224
  metrics:
    accuracy: 0.7731
    mpca: 0.4971
    macro_f1: 0.5196
  split: caviar:all
  mlflow_run: e465ae8db2ac4050ba49353af93723ed
  command: pairint transfer stage2 fit.batch_size=1024 trainer.max_epochs=12 callbacks.early_stopping.patience=4
  fps: null
  notes: ''
  extra: {}
