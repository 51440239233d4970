"""The pivot task of paper 000 and everything run on it.

* :mod:`.episode`: the task, defined once (reset, touch-only opening, end rules) and the
  one episode runner (typed trial specs and results; it reads the controllers' events,
  ends a trial on a fault with the safe close);
* :mod:`.demonstrations`: the recording protocol (a scripted demonstrator through the
  runner) and collecting the dataset;
* :mod:`.predictive`: training the model and the structure search;
* :mod:`.scripted_slip`: the reactive re-close on one slip, frame by frame;
* :mod:`.evaluation`: the look-ahead calibration, the pivot and transport evaluations;
* :mod:`.summary`, :mod:`.report`, :mod:`.figures`: trial records and summary
  dataclasses, section renderers, figures;
* :mod:`.main_job` (``slipkit demo``) and :mod:`.tasks` (the registered tasks and their
  configs).

Imports point down: tasks -> main_job -> evaluation, predictive, demonstrations ->
report, figures -> summary -> episode -> control, model, data, world.
"""
