"""KUKA RSI as both ends of the link agree on it: the Ethernet configuration file, the XML codec of
``<Rob>`` and ``<Sen>`` datagrams, and the RSI cycles. Used by the server (:mod:`rthshil.rsi`) and
the KR C4 emulator (:mod:`rsi_emulator`) alike. No sockets."""
