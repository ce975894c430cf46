site_name: ppl-publicself
site_description: "Bayesian theory of mind for reinforcement-learning agents: the PublicSelf model as a Pyro program"
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default

markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - attr_list
  - md_in_html
  - pymdownx.highlight
  - pymdownx.superfences

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            # read statically by griffe: no package import, no torch needed to build the docs
            allow_inspection: false
            show_source: false
            docstring_style: sphinx
            show_root_heading: false
            show_root_toc_entry: false
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2
            show_signature_annotations: false
            separate_signature: false

nav:
  - Home: index.md
  - Using it:
      - Command line: cli.md
      - The world: world.md
      - Policies: policies.md
  - Models and inference:
      - Models: models.md
      - Inference: inference.md
      - Sampler research: sampler-research.md
      - Intentionality: intentionality.md
  - The paper:
      - Reproducing the paper: reproduction.md
      - Simulated-observer study: simulated-study.md
      - Running the paper's study: human-study.md
      - Interpreting utterances: pragmatics.md
  - Food trucks: foodtrucks.md
  - Showing vs doing: showing.md
  - Sweeps on a cluster: scale.md
  - Benchmarks: benchmarks.md
  - Tests: tests.md
  - Limitations: limitations.md
  - API reference:
      - api/index.md
      - ppl_publicself: api/ppl_publicself.md
      - world: api/world.md
      - policies: api/policies.md
      - models: api/models.md
      - inference: api/inference.md
      - study: api/study.md
      - pragmatics: api/pragmatics.md
      - paper: api/paper.md
      - worlds: api/worlds.md
