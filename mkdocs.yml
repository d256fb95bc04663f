# The docs site: `make docs` builds it into build/site (mkdocs build --strict: a broken link, a
# missing page or a missing anchor fails the build; tests/test_docs.py builds it too).
site_name: octobench
site_description: A multi-agent RL benchmark on the hierarchical foraging CyberOctopus
docs_dir: docs
site_dir: build/site
# docs/README.md is the index (mkdocs takes README.md when there is no index.md).
exclude_docs: |
  hooks.py
  __pycache__/
# The env id pages, the leaderboard pages and the env table are generated from the registry and
# the committed leaderboards/*.csv at build time (docs/hooks.py says why).
hooks:
  - docs/hooks.py
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true
extra_javascript:
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: README.md
  - The model: model.md
  - The protocol: protocol.md
  - Environments: environments.md
  - Obstacles and the reflex: obstacles-and-reflex.md
  - Use octobench from your RL library: libraries.md
  - Put your algorithm on the board: submit.md
  - Baselines and results: results.md
  - Performance: performance.md
  - Run on a cluster: cluster.md
  - The command line: cli.md
  - Development: development.md
  - Package layout: layout.md
  - Lab notes: experiments.md
