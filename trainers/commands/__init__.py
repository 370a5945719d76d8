"""Sub-commands of ``warehouse-rl``: one module each, registered in ``trainers.cli``."""
