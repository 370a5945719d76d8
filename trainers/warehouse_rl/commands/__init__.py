"""Sub-commands of ``warehouse-rl``: one module each, registered in ``warehouse_rl.commands.cli``."""
