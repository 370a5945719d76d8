"""Adapters for other RL libraries, each imported lazily: ``warehouse_env.integrations.LIB``."""
