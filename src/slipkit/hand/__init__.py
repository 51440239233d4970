"""The barometric three-finger hand of paper 001 (touch, slip, rigid or deformable).

Layers, imports pointing down: ``experiments`` (episode runner, evaluations, reports, task
registration) > ``learn`` (training of the learned slip detectors) > ``control`` (touch,
slip detection, grip, rigidity probe: numpy only) | ``world`` (MuJoCo) | ``flex_reference``
> ``movement`` | ``sensors`` | ``objects`` | ``plots`` > ``deformable`` > ``interface``
(MuJoCo-free commands, observations, constants).
"""
