"""Gymnasium environments; importing this package registers ``qpshare/SharedControl-v0``.

>>> import gymnasium, qpshare.envs
>>> env = gymnasium.make("qpshare/SharedControl-v0", scenario="paper_room", safety_filter=True)
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from qpshare.envs.shared_control import ActionUser, SharedControlEnv

__all__ = ["ENV_ID", "ActionUser", "SharedControlEnv"]

ENV_ID = "qpshare/SharedControl-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="qpshare.envs.shared_control:SharedControlEnv")
