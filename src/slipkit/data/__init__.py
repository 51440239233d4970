"""Episodes on disk: the LeRobot v3 dataset layout (pyarrow only), targets, splits, normalisation."""
