site_name: dcct
site_description: Robust RL for robotic manipulation from pixels with lite ViT encoders and saliency maps
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  # No web fonts: the site builds and reads without the network.
  font: false
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
validation:
  nav:
    omitted_files: info
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - User guide:
      - Environments: environments.md
      - Demonstrations: demos.md
      - Learning core: learning_core.md
      - Training: training.md
      - The state oracle: state_sac.md
      - Privileged critic: privileged_critic.md
      - How a config becomes a run: build.md
      - Metrics: metrics.md
      - Experiments: experiments.md
      - Robustness: robustness.md
      - Performance: performance.md
      - Decisions: decisions.md
      - References: references.md
  - Results:
      - Index: results/README.md
      - Reach: results/cpu_reach/results.md
      - Push: results/cpu_push/results.md
      - Push, the goal marker against the unchanged recipe: results/cpu_push/compare_dcct-asym_vs_dcct-asym-allrows-aux-marker.md
      - Push, saliency under the privileged critic: results/cpu_push/compare_dcct-asym_vs_dcct-2view-asym.md
      - Push, dcct-asym against ferm-asym: results/cpu_push/compare_dcct-asym_vs_ferm-asym.md
      - Pick-and-Place: results/cpu_pick_and_place/results.md
      - Pick-and-Place, dcct-asym against ferm-asym: results/cpu_pick_and_place/compare_dcct-asym_vs_ferm-asym.md
      - Probes: results/probes/README.md
      - Reach, previous recipe: results/cpu_reach.md
      - Robustness, Reach: results/robustness_reach/README.md
      - Robustness, Push: results/robustness_push/README.md
      - Robustness, Reach, previous recipe: results/robustness_reach_cpu.md
      - The goal marker's pixels: results/goal_marker/README.md
      - Ablation, Transformer: results/ablation_transformer_cpu/report.md
      - Step cost, cpu preset: results/perf_cpu.md
  - API reference: api.md
