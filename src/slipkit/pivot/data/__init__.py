"""The pivot demonstrations as data, with pyarrow and numpy only (no lerobot, no torch).

* :mod:`.lerobot`: writing (resumable staging, then the v3 files) and reading datasets in
  the LeRobot v3.0 layout;
* :mod:`.dataset`: training samples from the recorded episodes (the paper's 60 inputs,
  the 20-step targets with the episode-end rule), splits and the training-split
  normalisation.
"""
