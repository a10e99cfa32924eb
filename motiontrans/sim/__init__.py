"""The simulated collection world (MuJoCo): models, scenes, tasks, scripted demonstrators and the
recorders that write sessions in the same MCAP format as the real devices."""
