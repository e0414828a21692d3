"""The base: small helpers every layer uses (configuration, statistics, HOST:PORT, the one JSON
writer, the one figure writer, lazy exports). It imports nothing of rthshil."""
