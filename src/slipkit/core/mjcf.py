"""Helpers shared by the MuJoCo worlds (MJCF text generated from configs)."""

from __future__ import annotations

from collections.abc import Callable, Iterable

import mujoco

__all__ = ["fmt", "compile_once"]


def fmt(values: Iterable[float]) -> str:
    """Numbers as an MJCF attribute value."""
    return " ".join(f"{v:.6g}" for v in values)


def compile_once(world, key, build_xml: Callable[[], str]) -> bool:
    """Give ``world`` (``_model``, ``_data``, ``_model_key``) the model for ``key``.

    The same key as last time only resets the data (compiling costs milliseconds per
    episode); a new key compiles ``build_xml()``. Returns True when a model was compiled, so
    the caller re-reads its ids and addresses.
    """
    if world._model is not None and world._model_key == key:
        mujoco.mj_resetData(world._model, world._data)
        return False
    world._model = mujoco.MjModel.from_xml_string(build_xml())
    world._model_key = key
    world._data = mujoco.MjData(world._model)
    return True
