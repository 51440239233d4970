"""Training of the hand's learned slip detectors (paper 001), numpy only.

:mod:`.slip_detector` fits the logistic and the one-hidden-layer (``mlp``) classifiers on
recorded grasps; the controllers in :mod:`slipkit.hand.control.slip_detection` run the
result (:class:`~slipkit.hand.control.slip_detection.LogisticModel`).
"""
