"""Record episodes to MCAP and read them back: one file per `Episode`.

Every stage after collection works from these files, never from simulator memory, so
simulated and imported episodes take the same path. The topic layout is documented in
`llara_data.record.layout`; our JSON message schemas are package data in `schemas/`.
"""

from llara_data.record.mcap_reader import McapEpisodeError, read_cameras, read_episode, read_episode_meta
from llara_data.record.mcap_writer import write_episode

__all__ = ["McapEpisodeError", "read_cameras", "read_episode", "read_episode_meta", "write_episode"]
