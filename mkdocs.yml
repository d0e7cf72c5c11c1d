# The documentation site: `make docs` builds it into build/site with --strict, so a broken
# link, anchor, snippet or API reference fails the build (and so `make test`).
site_name: posedyn
site_description: >-
  Teach a position-controlled robot arm a contact task from a human demonstration: a pose
  dynamical system learned by diffeomorphic matching, admittance control, DMP and offline
  baselines, a MuJoCo UR5e cell.
docs_dir: docs
strict: true

theme:
  name: material
  # system fonts: the built site needs no network to read
  font: false
  features:
    - navigation.sections
    - navigation.top
    - toc.follow
    - content.code.copy

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      # index.md and stages.md take their shared parts from README.md (one source)
      base_path: [.]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # griffe reads the sources statically: the docs venv needs none of posedyn's
          # dependencies
          paths: [.]
          options:
            docstring_style: numpy
            docstring_section_style: table
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            members_order: source
            merge_init_into_class: true
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - Using posedyn:
      - The stages: stages.md
      - Looking at a run: viewing-runs.md
      - Bring your own robot recording: robot-recordings.md
      - Recordings of any arm (import-table): import-table.md
      - A mold from the recording: mold-from-recording.md
      - Demos of many strokes: strokes.md
      - Sweeps on a cluster: sweeps.md
      - A UR controller served by the cell (ursim): ursim.md
      - On a real UR arm (--robot): real-robot.md
      - File contracts: file-contracts.md
      - The shipped pipelines: pipelines.md
      - Physical ranges: ranges.md
  - Results:
      - Results: results.md
      - Paper mode: paper-mode.md
      - A realistic cell: realistic-cell.md
      - Speed and accuracy: speed.md
      - Scale: scale.md
      - The environment: environment.md
      - Result files:
          - Claims ensemble: results/ensemble.md
          - Interaction, every repeat: results/interaction-repeats.md
          - Paper vs layup, side by side: results/paper-vs-layup.md
          - Paper with an implicit eq. 17: results/paper-implicit-interaction.md
          - Paper's figures by window: results/paper-table.md
          - Paper's figures by window, layup: results/paper-table-layup.md
          - Short vs paper scale: results/paper-scale.md
          - Switches on layup.toml: results/switches-layup.md
          - Switches on paper.toml: results/switches-paper.md
          - Switches on realistic.toml: results/switches-realistic.md
          - Paper mode's plant: results/paper-plant.md
          - DS-form switches on layup.toml: results/switches-ds-form-layup.md
          - Tasks of many strokes: results/stroke-tasks.md
          - What each pipeline adds: results/pipeline-keys.md
          - Ideal vs realistic vs paper: results/realistic-table.md
          - Realistic cell, compare: results/realistic-comparison.md
          - Realistic cell, position loop: results/realistic-loop.md
          - Realism, one factor at a time: results/realism-sweep.md
          - Re-fixtured mold: results/refixture.md
          - Planner input: results/planner-input.md
          - Single sensor: results/single-sensor.md
          - A 1,000-run sweep: results/sweep-1000.md
          - Drift, MuJoCo 4.1.0: results/drift-mujoco-4.1.0.md
          - Drift, MuJoCo 4.2.0: results/drift-mujoco-4.2.0.md
  - Method and design:
      - The maths: maths.md
      - Design decisions: decisions.md
      - Architecture: architecture.md
      - Conventions: conventions.md
  - Checks:
      - What the checks catch: checks.md
      - Mutation testing: mutation.md
  - API reference:
      - The library: api/index.md
      - planners: api/planners.md
      - task: api/task.md
      - learning: api/learning.md
      - control: api/control.md
      - sim: api/sim.md
      - interfaces: api/interfaces.md
      - io: api/io.md
      - geometry: api/geometry.md
      - viz: api/viz.md
      - report: api/report.md
      - core modules: api/core.md
