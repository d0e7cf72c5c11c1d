"""One click command per module; each parses options and calls a stage function."""
