"""Things that produce observations: MuJoCo worlds now, real hardware later.

Import a world's module (``slipkit.worlds.pivot``) to load MuJoCo; this package itself
and :mod:`slipkit.worlds.base` / :mod:`slipkit.worlds.objects` do not.
"""
