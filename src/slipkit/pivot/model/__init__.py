"""The deep predictive model of paper 000: ``f(s, d, a, g) -> v``, the next 20 angles.

* :mod:`.dpm`: the network, its training on the demonstrations (PyTorch) and the export
  to one ONNX file;
* :mod:`.runtime`: the control loop's model, without torch
  (:class:`~.runtime.PredictiveModel`: onnxruntime or numpy, schema checked at load);
* :mod:`.evaluation`: per-horizon prediction errors next to the touch-only baselines.
"""
