"""Closing the loop: turning what a policy writes back into actions for the simulator."""

from llara_data.policy.text_action import action_from_text, action_text, through_text

__all__ = ["action_from_text", "action_text", "through_text"]
