# `trainer=ddp`: data-parallel training over 2 CPU processes (or trainer.accelerator=gpu trainer.devices=N)
defaults:
  - default
  - _self_
strategy: ddp
devices: 2
