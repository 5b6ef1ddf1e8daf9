"""Pre- and post-processors of ``beast_flow``: LeRobot's own steps (see ``_base.make_processors``)."""

from lerobot_policy_beast._base import make_processors as make_beast_flow_pre_post_processors

__all__ = ["make_beast_flow_pre_post_processors"]
