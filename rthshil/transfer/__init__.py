"""The transfer system in software: transport delays, actuator models (the 1-D ones, the arms on
Pinocchio, the Stewart platform) and their registry, the KR C4's imperfections, and the one plant
(pre-delay, motion, specimen, post-delay) that the virtual experiment and the emulator share.
Pure: no clock, no I/O."""
