"""Virtual time, buses and endpoints: the emulator's transport layer (stdlib and pyserial only)."""
