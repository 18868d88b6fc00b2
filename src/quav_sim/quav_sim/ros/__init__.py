"""The distributed system: the launcher, the simulator node, the node host, the domain probe, the transfer of trace parts. Imports every other part of quav_sim."""
