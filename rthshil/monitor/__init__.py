"""The live monitor: a browser page beside a run, the engineer's ControlDesk.

The real-time process publishes from its housekeeping side (:mod:`.feed`, a listener) over a
binary UDP wire (:mod:`.wire`); a separate monitor process (:mod:`.app`, started by
:mod:`.launch`) keeps the picture (:mod:`.state`), serves the page over a small asyncio HTTP
server (:mod:`.http`) with Server-Sent Events, and forwards the operator's token-checked actions.
:mod:`.replay` serves the same page over a recorded run.
"""
