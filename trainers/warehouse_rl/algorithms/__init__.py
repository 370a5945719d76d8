"""The independent learners: the shared AEC loop (``independent``), tabular Q-learning (``tabular_q``), DQN
(``dqn``, its networks behind ``q_networks`` with the ``stacked_q`` and ``torch_q`` backends, its ``replay``
memories) and what their checkpoints share (``checkpoints``, ``env_checks``)."""
