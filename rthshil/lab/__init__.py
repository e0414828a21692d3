"""The lab: the fully emulated experiment (server, emulator and simulated sensor over real UDP and
CAN in one process), the latency check of the link, and the loopback confirmation of a study."""
