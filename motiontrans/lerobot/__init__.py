"""LeRobotDataset v3.0: export of the shards (:mod:`.export`) and import of LeRobot robot datasets
as recording-format sessions (:mod:`.import_`); the layout constants live in :mod:`.layout`."""
