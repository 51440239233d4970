"""Controllers of the hand (paper 001): numpy only, no MuJoCo, no torch.

Each controller takes a :class:`~slipkit.hand.interface.HandObservation` per control period
and returns an :class:`~slipkit.core.control.Action` (a
:class:`~slipkit.hand.interface.HandCommand` and the events of :mod:`.events`), plus a
``diagnostics()`` dataclass:

* :mod:`.touch`: close until touch (:class:`~.touch.TouchCloser`);
* :mod:`.slip_detection`: the slip detectors (their names: ``DETECTOR_NAMES``) and the
  learned detector's numpy runtime (training lives in :mod:`slipkit.hand.learn`);
* :mod:`.grip`: grip rules after touch (their names: ``GRIP_NAMES``) and the load grips;
* :mod:`.hold`: a detector and a grip rule as one controller (:class:`~.hold.HoldController`);
* :mod:`.rigidity`: the paper's classification grasp and the rigid/deformable classifiers.
"""
