"""The pivot gripper of paper 000: predict how a grasped bar will turn, stop it at a target.

A parallel gripper with two 4x7 tactile pads holds a bar; it opens slightly so the bar
pivots under gravity and re-closes when a controller, from touch alone, says the bar will
come to rest at the target angle (the deep predictive model looks 20 steps ahead).

Layers, imports pointing down (checked by import-linter): ``env`` (Gymnasium) >
``experiments`` (the pivot task and its one episode runner, demonstrations, training,
evaluations, reports, task registration) > ``model`` (the deep predictive model: training
with torch, the torch-free runtime, prediction errors) > ``control`` (touch-only
controllers: numpy only) | ``data`` (LeRobot datasets, training samples) | ``world``
(MuJoCo) > ``sensors`` | ``objects`` | ``plots`` > ``interface`` (MuJoCo-free commands,
observations, constants).
"""
