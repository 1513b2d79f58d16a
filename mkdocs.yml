site_name: trav
site_description: Self-supervised traversability labeling and estimation for mobile robots with a camera and a LiDAR
repo_name: trav
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Using trav: usage.md
  - Data:
      - Datasets: datasets.md
      - The folder format: folder-format.md
      - Bring your own robot: bring-your-own-robot.md
      - The synthetic world: synthetic-world.md
  - Deploy:
      - Predictor, map, export: deploy.md
      - The ROS 2 node: ros2.md
      - Learning while driving: online.md
  - Results: results.md
  - Benchmarks: benchmarks.md
  - Development:
      - Design: design.md
      - Tests and plugins: development.md
      - Mutation check: mutation.md
  - API reference:
      - Predictor: api/predictor.md
      - TraversabilityMap: api/mapping.md
      - OnlineLearner: api/online.md
      - Frame, Sequence, Calib: api/data.md
      - The Labeler contract: api/labeler.md
      - Registries: api/registry.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            # trav's docstrings list several parameters on one line ("c_step, c_slope: ...")
            # and state dtypes and shapes in words: not griffe's one-name, typed form
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            members_order: source
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
