"""The experimental site: OpenSees' ``genericClient`` and OpenFresco's ActorSite clients drive the lab
(the emulated one, or a real KR C4 and sensor) through ``rthshil site``: the byte transports, the
client sessions, the listener that admits one client, and the run."""
