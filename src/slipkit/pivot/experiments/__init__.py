"""pivot/experiments: the pivot task and everything run on it.

``episode`` (the task, defined once: reset, touch-only opening, end rules; the one episode
runner with typed trial specs and results), ``demonstrations`` (recording and collecting
the dataset), ``predictive`` (training and the structure search), ``scripted_slip``,
``evaluation`` (calibration, the pivot and transport evaluations), ``summary`` (trial
records and summary dataclasses), ``report`` (section renderers), ``figures``,
``main_job`` (``slipkit demo``) and ``tasks`` (the registered tasks and their configs).
"""
