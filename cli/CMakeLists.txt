# cli/ — the magcal client command.
