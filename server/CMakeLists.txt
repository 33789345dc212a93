# server/ — the magcald binary.
