"""Control: what runs on the real-time PC each cycle. ILC (Eq. 1) and its self-tuning, NPC (Eq. 2),
the delay compensators, delay-aware alignment, the multirate hybrid loop, the trial driver and
the record of a trial. Pure and synchronous: no clock, no I/O."""
