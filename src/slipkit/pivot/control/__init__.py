"""pivot/control: the paper-000 controllers, touch-only, MuJoCo- and torch-free.

``estimation`` (the touch angle estimate), ``protocol`` (hold, open, re-close; the events
and diagnostics every controller speaks), ``baselines`` (open-loop timing, reactive),
``lookahead`` (fixed and adaptive look-ahead, the look-ahead fit), ``corrective`` (the
two-stage controller) and ``catalog`` (controllers by name).
"""
