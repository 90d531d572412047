models:
- name: stage2-none-geometry
  config: conf/stage2.yaml backbone=none features.set=geometry data=demo
  params: 70019
  flops: 136960
  metrics:
    accuracy: 0.572
    mpca: 0.4217
    macro_f1: 0.4246
  split: demo:test
  mlflow_run: e978dda4a0bf42b5b8ba5f31ebff0ded
  command: 'pairint ablation data=demo ''flows=[{backend: dis, scale: 0.5}]'' out=runs/demo/ablation'
  fps: null
  notes: mean over seeds 42/59/108; MLflow run of seed 42
  extra: {}
- name: stage2-none-motion-person
  config: conf/stage2.yaml backbone=none features.set=motion data=demo flow=dis flow.scale=0.5
  params: 83843
  flops: 164608
  metrics:
    accuracy: 0.7054
    mpca: 0.7165
    macro_f1: 0.6284
  split: demo:test
  mlflow_run: 4ec486f2bb024ae281f5cf68c5e5d661
  command: 'pairint ablation data=demo ''flows=[{backend: dis, scale: 0.5}]'' out=runs/demo/ablation'
  fps: null
  notes: mean over seeds 42/59/108; MLflow run of seed 42
  extra: {}
- name: stage2-none-both-person
  config: conf/stage2.yaml backbone=none features.set=both data=demo flow=dis flow.scale=0.5
  params: 86403
  flops: 169728
  metrics:
    accuracy: 0.8761
    mpca: 0.9008
    macro_f1: 0.8517
  split: demo:test
  mlflow_run: 3e29596d1bd04194ac0d158e720ed370
  command: 'pairint ablation data=demo ''flows=[{backend: dis, scale: 0.5}]'' out=runs/demo/ablation'
  fps: null
  notes: mean over seeds 42/59/108; MLflow run of seed 42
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
    pair_ap: 0.9532
    group_f1: 0.8762
  split: caviar:val
  mlflow_run: d7a4ba3f7e6f4f3cb94a799b78d285be
  command: pairint train stage1 data=caviar data.root=../shared/data/caviar out=runs/caviar/s1
  fps: null
  notes: ''
  extra:
    baselines:
      distance:
        membership_accuracy: 0.9651
        pair_f1: 0.8608
      logistic_regression:
        membership_accuracy: 0.9577
        pair_f1: 0.8245
      singletons:
        membership_accuracy: 0.878
        pair_f1: 0.0
- name: stage2-caviar-track
  config: runs/caviar/s2/eval/config.yaml
  params: 71043
  flops: 139008
  metrics:
    accuracy: 0.93
    mpca: 0.8926
    macro_f1: 0.8926
  split: caviar:val
  mlflow_run: 6ab0c6b438f04c02b77afa070fa8c278
  command: pairint train stage2 data=caviar data.root=../shared/data/caviar features=motion
    stage1_checkpoint=runs/caviar/s1/best.ckpt out=runs/caviar/s2; pairint evaluate
    stage2 checkpoint=runs/caviar/s2/best.ckpt data=caviar data.root=../shared/data/caviar
    stage1_checkpoint=runs/caviar/s1/best.ckpt out=runs/caviar/s2/eval
  fps: null
  notes: ''
  extra:
    group_activity:
      accuracy_predicted_groups: 0.83
      accuracy_true_groups: 0.93
- name: stage1-demo
  config: runs/demo/stage1/config.yaml
  params: 46
  flops: 90
  metrics:
    membership_accuracy: 0.7775
    pair_f1: 0.6606
    pair_precision: 0.8056
    pair_recall: 0.5599
    pair_ap: 0.7992
    group_f1: 0.7968
  split: demo:val
  mlflow_run: 754af5a5c953454b80f9985add91b64b
  command: make train (pairint train stage1 data=demo out=runs/demo/stage1)
  fps: null
  notes: ''
  extra:
    baselines:
      distance:
        membership_accuracy: 0.5766
        pair_f1: 0.429
      logistic_regression:
        membership_accuracy: 0.6989
        pair_f1: 0.6209
      singletons:
        membership_accuracy: 0.4563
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
- name: stage2-caviar-none-motion-track-person-cv
  config: conf/cv.yaml data=caviar features.set=motion features.motion=track backbone=none
  params: 80771
  flops: 158464
  metrics:
    accuracy: 0.8773
    mpca: 0.8704
    macro_f1: 0.8727
  split: caviar:leave-one-scene-out over 8 dev scenes (8 folds, 3 seeds)
  mlflow_run: aa02779640ca4a0fb9df7826b509eeee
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
    pair_precision: 0.8612
    pair_recall: 0.4832
    pair_f1: 0.6191
    pair_ap: 0.8214
    membership_accuracy: 0.8034
    group_f1: 0.8028
    calibration_error: 0.0231
  split: demo:test
  mlflow_run: b247ae2a0682406aa8971191185dfb9d
  command: pairint transfer stage1 'sources=[demo,caviar,mix]' 'targets=[demo,caviar,eth_ucy]'
    roots.caviar=../shared/data/caviar roots.eth_ucy=../shared/data/eth_ucy out=runs/transfer
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-demo-to-caviar
  config: runs/transfer/demo/config.yaml
  params: 46
  flops: 90
  metrics:
    pair_precision: 0.8083
    pair_recall: 0.7549
    pair_f1: 0.7807
    pair_ap: 0.8689
    membership_accuracy: 0.9381
    group_f1: 0.7851
    calibration_error: 0.043
  split: caviar:all
  mlflow_run: b247ae2a0682406aa8971191185dfb9d
  command: pairint transfer stage1 'sources=[demo,caviar,mix]' 'targets=[demo,caviar,eth_ucy]'
    roots.caviar=../shared/data/caviar roots.eth_ucy=../shared/data/eth_ucy out=runs/transfer
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-caviar-to-demo
  config: runs/transfer/caviar/config.yaml
  params: 46
  flops: 90
  metrics:
    pair_precision: 0.5335
    pair_recall: 0.8183
    pair_f1: 0.6459
    pair_ap: 0.6792
    membership_accuracy: 0.605
    group_f1: 0.6007
    calibration_error: 0.126
  split: demo:all
  mlflow_run: 14b31b90afb1497eb2396a1cd2e8ce88
  command: pairint transfer stage1 'sources=[demo,caviar,mix]' 'targets=[demo,caviar,eth_ucy]'
    roots.caviar=../shared/data/caviar roots.eth_ucy=../shared/data/eth_ucy out=runs/transfer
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
    pair_ap: 0.9532
    membership_accuracy: 0.9715
    group_f1: 0.8762
    calibration_error: 0.0127
  split: caviar:val
  mlflow_run: 14b31b90afb1497eb2396a1cd2e8ce88
  command: pairint transfer stage1 'sources=[demo,caviar,mix]' 'targets=[demo,caviar,eth_ucy]'
    roots.caviar=../shared/data/caviar roots.eth_ucy=../shared/data/eth_ucy out=runs/transfer
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-mix-to-demo
  config: runs/transfer/mix/config.yaml
  params: 46
  flops: 90
  metrics:
    pair_precision: 0.8664
    pair_recall: 0.5567
    pair_f1: 0.6779
    pair_ap: 0.8409
    membership_accuracy: 0.814
    group_f1: 0.7955
    calibration_error: 0.0349
  split: demo:test
  mlflow_run: 941cebb5396a4ba487538bec35fd5806
  command: pairint transfer stage1 'sources=[demo,caviar,mix]' 'targets=[demo,caviar,eth_ucy]'
    roots.caviar=../shared/data/caviar roots.eth_ucy=../shared/data/eth_ucy out=runs/transfer
  fps: null
  notes: ''
  extra: {}
- name: stage1-scale_free-mix-to-caviar
  config: runs/transfer/mix/config.yaml
  params: 46
  flops: 90
  metrics:
    pair_precision: 0.8325
    pair_recall: 0.8611
    pair_f1: 0.8466
    pair_ap: 0.9255
    membership_accuracy: 0.9619
    group_f1: 0.8466
    calibration_error: 0.0243
  split: caviar:val
  mlflow_run: 941cebb5396a4ba487538bec35fd5806
  command: pairint transfer stage1 'sources=[demo,caviar,mix]' 'targets=[demo,caviar,eth_ucy]'
    roots.caviar=../shared/data/caviar roots.eth_ucy=../shared/data/eth_ucy out=runs/transfer
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-person-demo-to-demo
  config: runs/transfer-stage2/demo/config.yaml
  params: 82307
  flops: 161536
  metrics:
    accuracy: 0.8054
    mpca: 0.8504
    macro_f1: 0.7733
  split: demo:test
  mlflow_run: f94afbdbb70540b9b6e56d4512f6f430
  command: pairint transfer stage2 'sources=[demo,caviar,mix]' 'targets=[demo,caviar]'
    roots.caviar=../shared/data/caviar out=runs/transfer-stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-person-demo-to-caviar
  config: runs/transfer-stage2/demo/config.yaml
  params: 82307
  flops: 161536
  metrics:
    accuracy: 0.8146
    mpca: 0.7963
    macro_f1: 0.5363
  split: caviar:all
  mlflow_run: f94afbdbb70540b9b6e56d4512f6f430
  command: pairint transfer stage2 'sources=[demo,caviar,mix]' 'targets=[demo,caviar]'
    roots.caviar=../shared/data/caviar out=runs/transfer-stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-person-caviar-to-demo
  config: runs/transfer-stage2/caviar/config.yaml
  params: 82307
  flops: 161536
  metrics:
    accuracy: 0.5371
    mpca: 0.4948
    macro_f1: 0.4209
  split: demo:all
  mlflow_run: 64349a15e8d64b988fd91e872d6cd69d
  command: pairint transfer stage2 'sources=[demo,caviar,mix]' 'targets=[demo,caviar]'
    roots.caviar=../shared/data/caviar out=runs/transfer-stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-person-caviar-to-caviar
  config: runs/transfer-stage2/caviar/config.yaml
  params: 82307
  flops: 161536
  metrics:
    accuracy: 0.9225
    mpca: 0.8879
    macro_f1: 0.8827
  split: caviar:val
  mlflow_run: 64349a15e8d64b988fd91e872d6cd69d
  command: pairint transfer stage2 'sources=[demo,caviar,mix]' 'targets=[demo,caviar]'
    roots.caviar=../shared/data/caviar out=runs/transfer-stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-person-mix-to-demo
  config: runs/transfer-stage2/mix/config.yaml
  params: 82307
  flops: 161536
  metrics:
    accuracy: 0.7772
    mpca: 0.8007
    macro_f1: 0.7297
  split: demo:test
  mlflow_run: 0d33353d73ac4013869d8676ab74eacf
  command: pairint transfer stage2 'sources=[demo,caviar,mix]' 'targets=[demo,caviar]'
    roots.caviar=../shared/data/caviar out=runs/transfer-stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-motion-person-mix-to-caviar
  config: runs/transfer-stage2/mix/config.yaml
  params: 82307
  flops: 161536
  metrics:
    accuracy: 0.9125
    mpca: 0.8409
    macro_f1: 0.8586
  split: caviar:val
  mlflow_run: 0d33353d73ac4013869d8676ab74eacf
  command: pairint transfer stage2 'sources=[demo,caviar,mix]' 'targets=[demo,caviar]'
    roots.caviar=../shared/data/caviar out=runs/transfer-stage2
  fps: null
  notes: ''
  extra: {}
- name: stage2-demo
  config: runs/demo/stage2/eval/config.yaml
  params: 86403
  flops: 169728
  metrics:
    accuracy: 0.8772
    mpca: 0.908
    macro_f1: 0.8545
  split: demo:test
  mlflow_run: a9c3c0cb045b4ba6bf3fa87b83d727e6
  command: make train; pairint evaluate stage2 checkpoint=runs/demo/stage2/best.ckpt
    data.split=test out=runs/demo/stage2/eval
  fps: null
  notes: ''
  extra:
    group_activity:
      accuracy_predicted_groups: 0.6807
      accuracy_true_groups: 0.8845
