site_name: warehouse-env
site_description: A multi-robot warehouse for reinforcement learning (PettingZoo), after Dalbom and Eriksson (KTH, 2019)
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features: [content.code.copy, navigation.sections]
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            members_order: source
            show_root_heading: true
nav:
  - Home: index.md
  - Environment: environment.md
  - Batch simulator: vector_env.md
  - Planning: planning.md
  - Trainers: trainers.md
  - Determinism: determinism.md
  - Shared policy: shared_policy.md
  - Results: results.md
  - Benchmarks: benchmarks.md
  - Integrations:
      - Overview: integrations.md
      - SuperSuit + SB3: integrations/supersuit.md
      - RLlib: integrations/rllib.md
      - Tianshou: integrations/tianshou.md
      - AgileRL: integrations/agilerl.md
      - TorchRL: integrations/torchrl.md
      - BenchMARL: integrations/benchmarl.md
  - Scaling past one machine: scaling.md
  - API reference: api.md
