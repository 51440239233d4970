"""The pivot gripper's sensors as numpy models, used by the world and usable behind hardware.

* :mod:`.tactile`: the static 4x7 taxel arrays (gain spread, dead taxels, noise,
  quantisation) and the dynamic (vibration) channel of each finger;
* :mod:`.accelerometer`: the object-mounted accelerometer, the source of the
  demonstrations' angle labels.
"""
