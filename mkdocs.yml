site_name: sparq-replay
# The address the site is served from: no public host exists yet, so by default the one `mkdocs serve` uses
# (docs/install.md); a deployment sets SPARQ_REPLAY_SITE_URL.
site_url: !ENV [SPARQ_REPLAY_SITE_URL, "http://127.0.0.1:8000/"]
site_description: Dense human-in-the-loop RL logs for SPARQ cube picking, replayable under any query policy and budget.
docs_dir: docs
site_dir: site
strict: true
hooks:
  - docs/hooks/changelog.py
  - docs/hooks/api_roles.py
  - docs/hooks/figures.py
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - def_list
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_signature_annotations: true
            separate_signature: true
            heading_level: 3
nav:
  - Home: index.md
  - Installation: install.md
  - Getting started: getting-started.md
  - "Tutorial: your own query policy": tutorial.md
  - Commands:
      - "collect and runs": collect.md
      - "frontier (replay)": replay.md
      - "frontier --online": online-frontier.md
      - "validate": fidelity.md
      - "frontier --replay chain, model": chain.md
      - "explain and ceiling": explain.md
      - "label, relabel, teacher": label.md
      - "tune": tuning.md
      - "sql, table, plots": analysis.md
      - "--ray": scale.md
      - "check and robustness": robustness.md
      - "Shared words": cli.md
  - Method:
      - Task: task.md
      - Learner: learner.md
      - Query policies: querying.md
      - Statistics: statistics.md
      - Schema: schema.md
      - Reproducibility: reproducibility.md
  - Results:
      - "The chain replay": results/chain.md
      - "The replay against online runs": results/fidelity.md
      - "The online frontier": results/online-frontier.md
      - "Tuning studies": results/tuning.md
      - "The explainer": results/explain.md
      - "A replay frontier's bounds": results/replay.md
      - "The labelling page": results/label.md
      - "Scaling": results/scale.md
      - "The main job's time": results/main-job.md
      - "Collecting": results/collect.md
      - "DuckDB over the logs": results/analysis.md
      - "Robustness": results/robustness.md
      - "Reproducibility": results/reproducibility.md
      - "The discount": results/task.md
      - "The diverse-objects task": results/task-objects.md
      - "The designs against the cases": results/statistics.md
      - Paper scale: paper-results.md
      - "The quick log's validation tables": fidelity/quick-tables.md
  - Help:
      - Glossary: glossary.md
      - FAQ: faq.md
      - Troubleshooting: troubleshooting.md
      - Changelog: changelog.md
  - Code:
      - Architecture: architecture.md
      - API reference: api.md
