"""Training: `einet.train.trainer.train(RunData(...), run_folder, TrainConfig(...))`, behind `einet train`."""
