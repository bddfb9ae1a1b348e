"""LeRobot's dataset format as llara-data writes and reads it: the v3.0 layout and our
features (`layout`), and MP4 video through PyAV (`video`), shared by `export.lerobot` and
`importers.lerobot`."""
