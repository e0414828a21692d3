"""Force/torque sensor on CAN: protocol codec, asyncio driver and a simulated sensor."""
