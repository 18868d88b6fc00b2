"""One run in process: the engine, its online metrics, its output files and progress. Imports only quav_sim.world."""
