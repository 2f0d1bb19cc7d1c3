"""pose: arm pose from the watch: calibration, features, models, training, inference, evaluation."""
