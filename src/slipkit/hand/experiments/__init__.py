"""The hand's experiments (paper 001): the episode runner, the evaluations, their reports.

* :mod:`.episode`: the one episode runner (object, world reset, controllers driven until
  their Done/Fault events, many trials on an executor);
* :mod:`.hold_trial`, :mod:`.hold_metrics`, :mod:`.hold`, :mod:`.hold_report`: the hold
  evaluation (typed trial spec and result, metrics, the run, summary and report);
* :mod:`.rigidity_trial`, :mod:`.rigidity`, :mod:`.rigidity_report`: the rigidity
  evaluation and its calibration;
* :mod:`.tasks`: their registration (``evaluate --task hold``, ``evaluate --task
  rigidity``, ``calibrate-rigidity``).

Imports point down: tasks -> runs -> reports -> trials -> episode -> control / world.
"""
