"""What the commands do: train / evaluate each stage, the ablation grid. The CLI only parses arguments."""
