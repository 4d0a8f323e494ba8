"""The cop-balance commands, one module per group; each has ``add_parser(sub)``."""
