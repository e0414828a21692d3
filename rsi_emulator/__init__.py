"""The KR C4 and robot stand-in (RSI client emulator). Built on the rthshil core."""
