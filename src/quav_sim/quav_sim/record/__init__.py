"""Bags and what is drawn from them: the recorder node, reading, writing, replaying, repairing, checking and analysing MCAP bags, the figures. Imports quav_sim.world and quav_sim.run."""
