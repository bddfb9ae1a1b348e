"""The simulated tabletop: a VIMA-Bench look-alike in pybullet, every asset made at run time.

The world, physics and rendering layer: it knows no task. `llara_data.tasks` builds
episodes on it (`tasks.episode_loop.simulate_episode(task, seed, partition)` turns a task
name and a seed into an Episode, byte for byte the same every time). What task authors use:

- `shapes`: the shape registry by VIMA's names (`SHAPES`, `get_shape`,
  `shapes_of_kind(DRAGGED | BASE | PROP)`), each with its symmetry, profile and size.
- `textures`: the texture registry by VIMA's names (`TEXTURES`, `get_texture`) and the
  partition sets `DRAGGED_TRAIN`, `BASE_TRAIN`, `UNSEEN` (`tasks.base.partition_textures`
  maps L1-L4 onto them).
- `world.World`: add and remove objects, poses, settling, downward probes, rendering
  (`render`, `observe`); one pybullet client each.
- `primitives`: the suction `pick_place` and the spatula `push`, and `execute(world,
  action)` for an `episode.Action`.
- `prompt_assets.Studio`: prompt images of one object alone or of a scene, with the
  episode's segmentation ids (`tasks.episode_loop` makes them from a task's `TaskState`).
- `poses`: yaw <-> quaternion, angle wrapping, yaw error under a shape's symmetry.
- `cameras`: VIMA's front and top cameras and the table-to-pixel mappings.

Behind them: `meshes` and `outlines` (geometry), `patterns` (texture images),
`rendering` (TinyRenderer over a cached backdrop), `workspace` (table and ground),
`bullet` (the pybullet client and its pool); `audit.contact_sheet` draws a picture of it all.
"""
