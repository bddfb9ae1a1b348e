"""Rerun audit of sampled episodes: images, segmentation, boxes, actions and conversations.

The names below load `rerun` on first use, not on import, so that `llara_data_cli.audit`
(imported whenever the `llara-data` parser is built) stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from llara_data.audit.recording import AuditEpisode, episode_root, write_audit

__all__ = ["AuditEpisode", "episode_root", "write_audit"]
DEFAULT_EPISODES = 3  # an audit's sample size when neither a count nor an episode id is asked for


def __getattr__(name: str) -> Any:
    if name in __all__:
        from llara_data.audit import recording

        return getattr(recording, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
